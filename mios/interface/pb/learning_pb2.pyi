from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class StartRequest(_message.Message):
    __slots__ = ("problem_toml", "agents", "algorithm", "trials", "seed", "db", "prior", "out_dir")
    PROBLEM_TOML_FIELD_NUMBER: _ClassVar[int]
    AGENTS_FIELD_NUMBER: _ClassVar[int]
    ALGORITHM_FIELD_NUMBER: _ClassVar[int]
    TRIALS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    DB_FIELD_NUMBER: _ClassVar[int]
    PRIOR_FIELD_NUMBER: _ClassVar[int]
    OUT_DIR_FIELD_NUMBER: _ClassVar[int]
    problem_toml: str
    agents: _containers.RepeatedScalarFieldContainer[str]
    algorithm: str
    trials: int
    seed: int
    db: str
    prior: str
    out_dir: str
    def __init__(self, problem_toml: _Optional[str] = ..., agents: _Optional[_Iterable[str]] = ..., algorithm: _Optional[str] = ..., trials: _Optional[int] = ..., seed: _Optional[int] = ..., db: _Optional[str] = ..., prior: _Optional[str] = ..., out_dir: _Optional[str] = ...) -> None: ...

class StartReply(_message.Message):
    __slots__ = ("experiment",)
    EXPERIMENT_FIELD_NUMBER: _ClassVar[int]
    experiment: str
    def __init__(self, experiment: _Optional[str] = ...) -> None: ...

class ExperimentRef(_message.Message):
    __slots__ = ("experiment",)
    EXPERIMENT_FIELD_NUMBER: _ClassVar[int]
    experiment: str
    def __init__(self, experiment: _Optional[str] = ...) -> None: ...

class StopReply(_message.Message):
    __slots__ = ("stopped",)
    STOPPED_FIELD_NUMBER: _ClassVar[int]
    stopped: bool
    def __init__(self, stopped: _Optional[bool] = ...) -> None: ...

class ExperimentStatus(_message.Message):
    __slots__ = ("experiment", "state", "trials_done", "trials_total", "successes", "best_cost", "best_parameters_json", "summary_json", "error")
    EXPERIMENT_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    TRIALS_DONE_FIELD_NUMBER: _ClassVar[int]
    TRIALS_TOTAL_FIELD_NUMBER: _ClassVar[int]
    SUCCESSES_FIELD_NUMBER: _ClassVar[int]
    BEST_COST_FIELD_NUMBER: _ClassVar[int]
    BEST_PARAMETERS_JSON_FIELD_NUMBER: _ClassVar[int]
    SUMMARY_JSON_FIELD_NUMBER: _ClassVar[int]
    ERROR_FIELD_NUMBER: _ClassVar[int]
    experiment: str
    state: str
    trials_done: int
    trials_total: int
    successes: int
    best_cost: float
    best_parameters_json: str
    summary_json: str
    error: str
    def __init__(self, experiment: _Optional[str] = ..., state: _Optional[str] = ..., trials_done: _Optional[int] = ..., trials_total: _Optional[int] = ..., successes: _Optional[int] = ..., best_cost: _Optional[float] = ..., best_parameters_json: _Optional[str] = ..., summary_json: _Optional[str] = ..., error: _Optional[str] = ...) -> None: ...

class TrialEvent(_message.Message):
    __slots__ = ("experiment", "trial", "parameters_json", "cost_json", "cost", "success", "agent", "seed", "best_cost", "done")
    EXPERIMENT_FIELD_NUMBER: _ClassVar[int]
    TRIAL_FIELD_NUMBER: _ClassVar[int]
    PARAMETERS_JSON_FIELD_NUMBER: _ClassVar[int]
    COST_JSON_FIELD_NUMBER: _ClassVar[int]
    COST_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_FIELD_NUMBER: _ClassVar[int]
    AGENT_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    BEST_COST_FIELD_NUMBER: _ClassVar[int]
    DONE_FIELD_NUMBER: _ClassVar[int]
    experiment: str
    trial: int
    parameters_json: str
    cost_json: str
    cost: float
    success: bool
    agent: str
    seed: int
    best_cost: float
    done: bool
    def __init__(self, experiment: _Optional[str] = ..., trial: _Optional[int] = ..., parameters_json: _Optional[str] = ..., cost_json: _Optional[str] = ..., cost: _Optional[float] = ..., success: _Optional[bool] = ..., agent: _Optional[str] = ..., seed: _Optional[int] = ..., best_cost: _Optional[float] = ..., done: _Optional[bool] = ...) -> None: ...
