from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class GetStateRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class State(_message.Message):
    __slots__ = ("time", "q", "dq", "tau_ext", "O_T_EE", "O_F_ext", "gripper_width", "gripper_grasped", "mode", "task_uuid", "error_json")
    TIME_FIELD_NUMBER: _ClassVar[int]
    Q_FIELD_NUMBER: _ClassVar[int]
    DQ_FIELD_NUMBER: _ClassVar[int]
    TAU_EXT_FIELD_NUMBER: _ClassVar[int]
    O_T_EE_FIELD_NUMBER: _ClassVar[int]
    O_F_EXT_FIELD_NUMBER: _ClassVar[int]
    GRIPPER_WIDTH_FIELD_NUMBER: _ClassVar[int]
    GRIPPER_GRASPED_FIELD_NUMBER: _ClassVar[int]
    MODE_FIELD_NUMBER: _ClassVar[int]
    TASK_UUID_FIELD_NUMBER: _ClassVar[int]
    ERROR_JSON_FIELD_NUMBER: _ClassVar[int]
    time: float
    q: _containers.RepeatedScalarFieldContainer[float]
    dq: _containers.RepeatedScalarFieldContainer[float]
    tau_ext: _containers.RepeatedScalarFieldContainer[float]
    O_T_EE: _containers.RepeatedScalarFieldContainer[float]
    O_F_ext: _containers.RepeatedScalarFieldContainer[float]
    gripper_width: float
    gripper_grasped: bool
    mode: str
    task_uuid: str
    error_json: str
    def __init__(self, time: _Optional[float] = ..., q: _Optional[_Iterable[float]] = ..., dq: _Optional[_Iterable[float]] = ..., tau_ext: _Optional[_Iterable[float]] = ..., O_T_EE: _Optional[_Iterable[float]] = ..., O_F_ext: _Optional[_Iterable[float]] = ..., gripper_width: _Optional[float] = ..., gripper_grasped: _Optional[bool] = ..., mode: _Optional[str] = ..., task_uuid: _Optional[str] = ..., error_json: _Optional[str] = ...) -> None: ...

class SkillSpec(_message.Message):
    __slots__ = ("skill", "name", "objects", "parameters_json")
    class ObjectsEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: str
        def __init__(self, key: _Optional[str] = ..., value: _Optional[str] = ...) -> None: ...
    SKILL_FIELD_NUMBER: _ClassVar[int]
    NAME_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    PARAMETERS_JSON_FIELD_NUMBER: _ClassVar[int]
    skill: str
    name: str
    objects: _containers.ScalarMap[str, str]
    parameters_json: str
    def __init__(self, skill: _Optional[str] = ..., name: _Optional[str] = ..., objects: _Optional[_Mapping[str, str]] = ..., parameters_json: _Optional[str] = ...) -> None: ...

class StartTaskRequest(_message.Message):
    __slots__ = ("skills", "queue")
    SKILLS_FIELD_NUMBER: _ClassVar[int]
    QUEUE_FIELD_NUMBER: _ClassVar[int]
    skills: _containers.RepeatedCompositeFieldContainer[SkillSpec]
    queue: bool
    def __init__(self, skills: _Optional[_Iterable[_Union[SkillSpec, _Mapping]]] = ..., queue: _Optional[bool] = ...) -> None: ...

class StartTaskReply(_message.Message):
    __slots__ = ("task_uuid",)
    TASK_UUID_FIELD_NUMBER: _ClassVar[int]
    task_uuid: str
    def __init__(self, task_uuid: _Optional[str] = ...) -> None: ...

class WaitForTaskRequest(_message.Message):
    __slots__ = ("task_uuid", "timeout")
    TASK_UUID_FIELD_NUMBER: _ClassVar[int]
    TIMEOUT_FIELD_NUMBER: _ClassVar[int]
    task_uuid: str
    timeout: float
    def __init__(self, task_uuid: _Optional[str] = ..., timeout: _Optional[float] = ...) -> None: ...

class TaskResult(_message.Message):
    __slots__ = ("task_uuid", "state", "success", "error_json", "duration", "cost", "heuristic", "result_json")
    class CostEntry(_message.Message):
        __slots__ = ("key", "value")
        KEY_FIELD_NUMBER: _ClassVar[int]
        VALUE_FIELD_NUMBER: _ClassVar[int]
        key: str
        value: float
        def __init__(self, key: _Optional[str] = ..., value: _Optional[float] = ...) -> None: ...
    TASK_UUID_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_FIELD_NUMBER: _ClassVar[int]
    ERROR_JSON_FIELD_NUMBER: _ClassVar[int]
    DURATION_FIELD_NUMBER: _ClassVar[int]
    COST_FIELD_NUMBER: _ClassVar[int]
    HEURISTIC_FIELD_NUMBER: _ClassVar[int]
    RESULT_JSON_FIELD_NUMBER: _ClassVar[int]
    task_uuid: str
    state: str
    success: bool
    error_json: str
    duration: float
    cost: _containers.ScalarMap[str, float]
    heuristic: float
    result_json: str
    def __init__(self, task_uuid: _Optional[str] = ..., state: _Optional[str] = ..., success: _Optional[bool] = ..., error_json: _Optional[str] = ..., duration: _Optional[float] = ..., cost: _Optional[_Mapping[str, float]] = ..., heuristic: _Optional[float] = ..., result_json: _Optional[str] = ...) -> None: ...

class StopTaskRequest(_message.Message):
    __slots__ = ("task_uuid", "empty_queue")
    TASK_UUID_FIELD_NUMBER: _ClassVar[int]
    EMPTY_QUEUE_FIELD_NUMBER: _ClassVar[int]
    task_uuid: str
    empty_queue: bool
    def __init__(self, task_uuid: _Optional[str] = ..., empty_queue: _Optional[bool] = ...) -> None: ...

class StopTaskReply(_message.Message):
    __slots__ = ("stopped",)
    STOPPED_FIELD_NUMBER: _ClassVar[int]
    stopped: bool
    def __init__(self, stopped: _Optional[bool] = ...) -> None: ...

class StreamStateRequest(_message.Message):
    __slots__ = ("rate", "duration")
    RATE_FIELD_NUMBER: _ClassVar[int]
    DURATION_FIELD_NUMBER: _ClassVar[int]
    rate: float
    duration: float
    def __init__(self, rate: _Optional[float] = ..., duration: _Optional[float] = ...) -> None: ...

class CallRequest(_message.Message):
    __slots__ = ("method", "params_json")
    METHOD_FIELD_NUMBER: _ClassVar[int]
    PARAMS_JSON_FIELD_NUMBER: _ClassVar[int]
    method: str
    params_json: str
    def __init__(self, method: _Optional[str] = ..., params_json: _Optional[str] = ...) -> None: ...

class CallReply(_message.Message):
    __slots__ = ("result_json", "error_json")
    RESULT_JSON_FIELD_NUMBER: _ClassVar[int]
    ERROR_JSON_FIELD_NUMBER: _ClassVar[int]
    result_json: str
    error_json: str
    def __init__(self, result_json: _Optional[str] = ..., error_json: _Optional[str] = ...) -> None: ...
