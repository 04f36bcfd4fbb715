from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable
from typing import ClassVar as _ClassVar, Optional as _Optional

DESCRIPTOR: _descriptor.FileDescriptor

class TelemetryFrame(_message.Message):
    __slots__ = ("subscription", "seq", "time", "q", "dq", "tau_ext", "O_T_EE", "O_F_ext", "gripper_width", "gripper_grasped", "mode", "task_uuid", "error_json")
    SUBSCRIPTION_FIELD_NUMBER: _ClassVar[int]
    SEQ_FIELD_NUMBER: _ClassVar[int]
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
    subscription: str
    seq: int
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
    def __init__(self, subscription: _Optional[str] = ..., seq: _Optional[int] = ..., time: _Optional[float] = ..., q: _Optional[_Iterable[float]] = ..., dq: _Optional[_Iterable[float]] = ..., tau_ext: _Optional[_Iterable[float]] = ..., O_T_EE: _Optional[_Iterable[float]] = ..., O_F_ext: _Optional[_Iterable[float]] = ..., gripper_width: _Optional[float] = ..., gripper_grasped: _Optional[bool] = ..., mode: _Optional[str] = ..., task_uuid: _Optional[str] = ..., error_json: _Optional[str] = ...) -> None: ...
