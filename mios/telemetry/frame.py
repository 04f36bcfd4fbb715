"""Protobuf encoding of telemetry datagrams (``mios.v1.TelemetryFrame``) and JSON/protobuf decoding."""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import Any

from mios.interface.pb import telemetry_pb2

_REPEATED = ("q", "dq", "tau_ext", "O_T_EE", "O_F_ext")


def encode_frame(sub_id: str, seq: int, t: float, state: dict[str, Any], fields: Iterable[str]) -> bytes:
    f = telemetry_pb2.TelemetryFrame(subscription=sub_id, seq=seq, time=t)
    for name in fields:
        value = state.get(name)
        if name in _REPEATED:
            getattr(f, name).extend(value or ())
        elif name == "gripper_width":
            f.gripper_width = float(value or 0.0)
        elif name == "gripper_grasped":
            f.gripper_grasped = bool(value)
        elif name == "mode":
            f.mode = str(value or "")
        elif name == "task_uuid":
            f.task_uuid = value or ""
        elif name == "error" and value is not None:
            f.error_json = json.dumps(value, default=str)
    return f.SerializeToString()


def decode_frame(data: bytes, encoding: str = "json") -> dict[str, Any]:
    """A datagram → the JSON-shaped dict (same keys for both encodings)."""
    if encoding == "json":
        out: dict[str, Any] = json.loads(data)
        return out
    f = telemetry_pb2.TelemetryFrame.FromString(data)
    d: dict[str, Any] = {"subscription": f.subscription, "seq": f.seq, "time": f.time}
    for name in _REPEATED:
        values = list(getattr(f, name))
        if values:
            d[name] = values
    for name in ("gripper_width", "gripper_grasped", "mode", "task_uuid"):
        if f.HasField(name):
            d[name] = getattr(f, name) if name != "task_uuid" else (f.task_uuid or None)
    if f.HasField("error_json"):
        d["error"] = json.loads(f.error_json)
    return d
