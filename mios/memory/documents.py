"""What memory stores, validated: environment objects, global parameters, skill defaults, task results.

Every public ``validate_*``/``ObjectRecord.from_dict`` either returns a canonical plain-JSON value or
raises :class:`mios.errors.ValidationError` naming the offending field; nothing is written before a
document has passed. Stored documents carry ``schema_version`` (:data:`SCHEMA_VERSION`) so that a later
release can migrate them (:func:`migrate`).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from mios.errors import StoreError, ValidationError
from mios.types import pose_from_column_major

SCHEMA_VERSION = 1

Kind = Literal["objects", "parameters", "skill_defaults", "results", "task_starts"]
KINDS: tuple[Kind, ...] = ("objects", "parameters", "skill_defaults", "results", "task_starts")
# the field of each document kind that names it (unique per robot)
KEY_FIELD: dict[Kind, str] = {
    "objects": "name",
    "parameters": "name",
    "skill_defaults": "skill",
    "results": "task_uuid",
    "task_starts": "task_uuid",  # a task's re-simulation seed (mios.viz.seed), one per started task
}
# fields the memory adds to a stored document (never accepted from a client)
STORED_FIELDS = ("_id", "robot", "seq", "schema_version", "updated_at")

TASK_STATES = ("succeeded", "failed", "stopped", "running")
_NAME_RE = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.:\-]{0,127}$")
_MAX_DEPTH = 16
_MAX_DOC_BYTES = 4 * 1024 * 1024
_INT64 = 2**63


def check_name(value: Any, field_name: str) -> str:
    """A robot, object, parameter or skill name: 1-128 chars of ``A-Za-z0-9_.:-``, not starting .:-"""
    if not isinstance(value, str) or not _NAME_RE.match(value):
        raise ValidationError(
            field_name,
            f"must be a name of 1-128 characters from A-Z a-z 0-9 _ . : - (not starting with . : -), "
            f"got {value!r}",
            valid="e.g. 'hole_approach'",
        )
    return value


def to_json(value: Any, field_name: str, depth: int = 0) -> Any:
    """Return ``value`` as plain JSON (dict/list/str/int/float/bool/None), refusing what is not.

    numpy scalars and arrays are converted; NaN/infinity, non-string keys, keys starting with ``$``
    or containing ``.`` (unreadable in MongoDB) and nesting deeper than 16 levels are refused.
    """
    if depth > _MAX_DEPTH:
        raise ValidationError(field_name, f"nested deeper than {_MAX_DEPTH} levels")
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.generic | np.ndarray):
        return to_json(value.tolist(), field_name, depth)
    if isinstance(value, int):
        if not -_INT64 <= value < _INT64:
            raise ValidationError(field_name, "integer does not fit in 64 bits")
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValidationError(field_name, "contains NaN or infinity", valid="finite numbers")
        return value
    if isinstance(value, list | tuple):
        return [to_json(v, f"{field_name}[{i}]", depth + 1) for i, v in enumerate(value)]
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for k, v in value.items():
            if not isinstance(k, str) or not k or k.startswith("$") or "." in k or "\x00" in k:
                raise ValidationError(
                    field_name, f"key {k!r} must be a non-empty string without '.', NUL or a leading '$'"
                )
            out[k] = to_json(v, f"{field_name}.{k}", depth + 1)
        return out
    raise ValidationError(
        field_name,
        f"{type(value).__name__} is not storable",
        valid="JSON: dict, list, str, number, bool, null",
    )


def _number(
    value: Any, field_name: str, *, minimum: float | None = None, optional: bool = True
) -> float | None:
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ValidationError(field_name, f"must be a number, got {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise ValidationError(field_name, "must be finite, got NaN or infinity")
    if minimum is not None and x < minimum:
        raise ValidationError(field_name, f"must be >= {minimum}, got {x}", valid=f">= {minimum}")
    return x


def _dict(value: Any, field_name: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValidationError(field_name, f"must be an object (dict), got {type(value).__name__}")
    out: dict[str, Any] = to_json(value, field_name)
    return out


def _check_keys(data: Mapping[str, Any], allowed: tuple[str, ...], what: str) -> None:
    if not isinstance(data, Mapping):
        raise ValidationError(what, f"must be an object (dict), got {type(data).__name__}")
    unknown = sorted(str(k) for k in data if k not in allowed)
    if unknown:
        raise ValidationError(
            unknown[0], f"unknown key in {what} (unknown: {', '.join(unknown)})", valid=list(allowed)
        )


OBJECT_FIELDS = ("name", "O_T_OB", "q", "grasp_width", "grasp_force", "mass", "geometry", "properties")


@dataclass(frozen=True)
class ObjectRecord:
    """An environment object: the pose ``O_T_OB`` (16 floats, 4x4 column-major, base frame) and what a
    skill needs to handle it. Units: m, N, kg; ``q`` is the joint configuration it was taught in."""

    name: str
    O_T_OB: tuple[float, ...]
    q: tuple[float, ...] | None = None
    grasp_width: float | None = None
    grasp_force: float | None = None
    mass: float | None = None
    geometry: Mapping[str, Any] = field(default_factory=dict, hash=False)
    properties: Mapping[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        check_name(self.name, "name")
        pose_from_column_major(self.O_T_OB, "O_T_OB")
        if len(self.O_T_OB) != 16:
            raise ValidationError("O_T_OB", "must have 16 elements")
        if self.q is not None and (len(self.q) != 7 or not all(math.isfinite(x) for x in self.q)):
            raise ValidationError("q", "must be 7 finite joint angles (rad)")
        for name in ("grasp_width", "grasp_force", "mass"):
            _number(getattr(self, name), name, minimum=0.0)
        for name in ("geometry", "properties"):  # read-only views of validated JSON
            object.__setattr__(self, name, MappingProxyType(_dict(getattr(self, name), name)))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ObjectRecord:
        """Validate a client's object (``name`` or, as in the command interface, ``object``)."""
        data = dict(data) if isinstance(data, Mapping) else data
        if isinstance(data, dict) and "object" in data:
            if "name" in data and data["name"] != data["object"]:
                raise ValidationError("object", "'object' and 'name' disagree")
            data["name"] = data.pop("object")
        _check_keys(data, OBJECT_FIELDS, "object")
        if "name" not in data:
            raise ValidationError("name", "missing: every object needs a name")
        if "O_T_OB" not in data:
            raise ValidationError("O_T_OB", "missing: 16 numbers, 4x4 column-major pose in the base frame")
        T = pose_from_column_major(data["O_T_OB"], "O_T_OB")
        q = data.get("q")
        q_t: tuple[float, ...] | None = None
        if q is not None:
            try:
                qa = np.asarray(q, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValidationError("q", "must be 7 numbers (rad)") from exc
            if qa.shape != (7,) or not np.all(np.isfinite(qa)):
                raise ValidationError("q", f"must be 7 finite numbers (rad), got shape {qa.shape}")
            q_t = tuple(float(x) for x in qa)
        return cls(
            name=check_name(data["name"], "name"),
            O_T_OB=tuple(float(x) for x in T.T.ravel()),
            q=q_t,
            grasp_width=_number(data.get("grasp_width"), "grasp_width", minimum=0.0),
            grasp_force=_number(data.get("grasp_force"), "grasp_force", minimum=0.0),
            mass=_number(data.get("mass"), "mass", minimum=0.0),
            geometry=_dict(data.get("geometry"), "geometry"),
            properties=_dict(data.get("properties"), "properties"),
        )

    @property
    def pose(self) -> np.ndarray:
        """The 4x4 homogeneous transform (a fresh array)."""
        return np.asarray(self.O_T_OB, dtype=np.float64).reshape(4, 4).T.copy()

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "O_T_OB": list(self.O_T_OB),
            "q": None if self.q is None else list(self.q),
            "grasp_width": self.grasp_width,
            "grasp_force": self.grasp_force,
            "mass": self.mass,
            "geometry": to_json(self.geometry, "geometry"),
            "properties": to_json(self.properties, "properties"),
        }


def validate_parameter(name: Any, value: Any) -> dict[str, Any]:
    """A global parameter document ``{"name", "value"}``; ``value`` is any JSON value."""
    return {"name": check_name(name, "name"), "value": to_json(value, name)}


def validate_skill_defaults(skill: Any, parameters: Any) -> dict[str, Any]:
    """Per-robot default parameters of one skill type ``{"skill", "parameters": {name: JSON}}``."""
    check_name(skill, "skill")
    params = _dict(parameters, "parameters")
    for k in params:
        check_name(k, f"parameters.{k}")
    return {"skill": skill, "parameters": params}


RESULT_FIELDS = (
    "task_uuid",
    "state",
    "success",
    "error",
    "duration",
    "cost",
    "heuristic",
    "skills",
    "name",
    "started_at",
    "finished_at",
    "context",
)


def validate_result(data: Any) -> dict[str, Any]:
    """A task result as produced by the task engine (INTERFACES.md ``wait_for_task``).

    Required: ``task_uuid`` (str), ``state`` (succeeded/failed/stopped/running), ``success`` (bool).
    Optional: ``error`` (null or ``{code, message, ...}``), ``duration`` (s, >= 0), ``cost``
    (``{term: number}``), ``heuristic`` (number), ``skills`` (list of per-skill records), ``name``,
    ``started_at``/``finished_at`` (unix s), ``context`` (free-form dict).
    """
    _check_keys(data, RESULT_FIELDS, "result")
    uuid = data.get("task_uuid")
    if not isinstance(uuid, str) or not 0 < len(uuid) <= 128 or uuid.startswith("$"):
        raise ValidationError("task_uuid", f"must be a non-empty string of <= 128 characters, got {uuid!r}")
    state = data.get("state")
    if state not in TASK_STATES:
        raise ValidationError(
            "state", f"must be one of {', '.join(TASK_STATES)}, got {state!r}", valid=TASK_STATES
        )
    success = data.get("success")
    if not isinstance(success, bool):
        raise ValidationError("success", f"must be true or false, got {success!r}")
    error = data.get("error")
    if error is not None:
        if not isinstance(error, Mapping) or not isinstance(error.get("code"), str):
            raise ValidationError("error", "must be null or {code: str, message: str, ...}")
        if not isinstance(error.get("message"), str):
            raise ValidationError("error.message", "must be a string")
    cost = _dict(data.get("cost"), "cost")
    for term, v in cost.items():
        _number(v, f"cost.{term}")
    skills = data.get("skills", [])
    if not isinstance(skills, list | tuple):
        raise ValidationError("skills", f"must be a list of skill records, got {type(skills).__name__}")
    for i, s in enumerate(skills):
        if not isinstance(s, Mapping):
            raise ValidationError(f"skills[{i}]", f"must be an object (dict), got {type(s).__name__}")
    name = data.get("name")
    if name is not None and not isinstance(name, str):
        raise ValidationError("name", f"must be a string, got {type(name).__name__}")
    out = {
        "task_uuid": uuid,
        "state": state,
        "success": success,
        "error": to_json(error, "error"),
        "duration": _number(data.get("duration"), "duration", minimum=0.0),
        "cost": cost,
        "heuristic": _number(data.get("heuristic"), "heuristic"),
        "skills": to_json(list(skills), "skills"),
        "name": name,
        "started_at": _number(data.get("started_at"), "started_at"),
        "finished_at": _number(data.get("finished_at"), "finished_at"),
        "context": _dict(data.get("context"), "context"),
    }
    return out


MAX_TASK_START_BYTES = 512 * 1024


def validate_task_start(data: Any) -> dict[str, Any]:
    """A task's re-simulation seed (:mod:`mios.viz.seed`): ``task_uuid`` (str), ``format`` (int),
    ``simulated`` (bool) and free-form JSON besides; at most :data:`MAX_TASK_START_BYTES` stored."""
    doc = _dict(data, "task_start")
    uuid = doc.get("task_uuid")
    if not isinstance(uuid, str) or not 0 < len(uuid) <= 128 or uuid.startswith("$"):
        raise ValidationError("task_uuid", f"must be a non-empty string of <= 128 characters, got {uuid!r}")
    if not isinstance(doc.get("format"), int) or not isinstance(doc.get("simulated"), bool):
        raise ValidationError("task_start", "needs format (int) and simulated (bool)")
    for k in STORED_FIELDS:
        doc.pop(k, None)
    size = len(json.dumps(doc, separators=(",", ":")))
    if size > MAX_TASK_START_BYTES:
        raise ValidationError("task_start", f"is {size} bytes, more than {MAX_TASK_START_BYTES}")
    return doc


def check_size(doc_json: str, what: str) -> None:
    if len(doc_json) > _MAX_DOC_BYTES:
        raise ValidationError(what, f"document is {len(doc_json)} bytes, more than {_MAX_DOC_BYTES}")


def migrate(kind: Kind, doc: dict[str, Any]) -> dict[str, Any]:
    """Bring a stored document to :data:`SCHEMA_VERSION` (refusing one written by a newer release)."""
    version = doc.get("schema_version", 1)
    if not isinstance(version, int) or version < 1:
        raise StoreError(f"{kind} document {doc.get('_id')!r} has an invalid schema_version {version!r}")
    if version > SCHEMA_VERSION:
        raise StoreError(
            f"{kind} document {doc.get('_id')!r} has schema_version {version}, newer than this release "
            f"({SCHEMA_VERSION}); upgrade mios",
            schema_version=version,
        )
    # version 1 is current: nothing to do. Later releases add `if version == 1: ...` steps here.
    return doc


def strip_stored(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The client's view of a stored document: without ``_id``, ``robot``, ``seq``, version, time."""
    return {k: v for k, v in doc.items() if k not in STORED_FIELDS}
