"""Turn a client's task request into skill instances, or refuse it before anything moves.

Every skill of the request is checked in order: its keys, its type (registry names and MIOS
aliases), its object roles (unknown or missing roles), the objects it names (resolved against the
taught objects in memory), and its parameters (per-robot skill defaults from memory, overridden
by the request, validated against the skill's domains). Any problem raises
:class:`~mios.errors.ValidationError` whose ``field`` is the full path in the request, e.g.
``skills[1].objects.Container`` (``valid`` = the known objects) or
``skills[0].parameters.f_push`` (``valid`` = its domain).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from mios.errors import ValidationError
from mios.memory import Memory, ObjectRecord
from mios.skills.registry import SkillRegistry
from mios.skills.skill import Skill
from mios.tasks.task import SkillRequest

SKILL_KEYS = ("skill", "name", "objects", "parameters")
MAX_SKILLS = 64


def _bare(err: ValidationError) -> str:
    prefix = f"{err.field}: "
    return err.message[len(prefix) :] if err.message.startswith(prefix) else err.message


def _prefixed(err: ValidationError, i: int) -> ValidationError:
    f = err.field
    if not (f == "skill" or f.startswith(("objects", "parameters", "name", "cost"))):
        f = f"parameters.{f}"
    data = {k: v for k, v in err.data.items() if k not in ("field", "valid")}
    return ValidationError(f"skills[{i}].{f}", _bare(err), valid=err.data.get("valid"), **data)


def object_for_skill(rec: ObjectRecord) -> dict[str, Any]:
    """A taught object as a skill's role binding: pose (4,4) plus its properties flattened."""
    out: dict[str, Any] = {**dict(rec.geometry), **dict(rec.properties)}
    for key in ("q", "grasp_width", "grasp_force", "mass"):
        value = getattr(rec, key)
        if value is not None:
            out[key] = list(value) if isinstance(value, tuple) else value
    out["name"] = rec.name
    out["O_T_OB"] = rec.pose
    return out


def prepare_skill(i: int, spec: Any, registry: SkillRegistry, memory: Memory) -> tuple[SkillRequest, Skill]:
    where = f"skills[{i}]"
    if not isinstance(spec, Mapping):
        raise ValidationError(where, "must be an object {skill, name?, objects, parameters}")
    unknown = sorted(str(k) for k in spec if k not in SKILL_KEYS)
    if unknown:
        raise ValidationError(f"{where}.{unknown[0]}", "unknown key", valid=list(SKILL_KEYS))
    type_name = spec.get("skill")
    if not isinstance(type_name, str):
        raise ValidationError(f"{where}.skill", "must be a skill type name", valid=registry.names())
    try:
        canonical = registry.resolve(type_name)
    except ValidationError as err:
        raise _prefixed(err, i) from None
    roles = registry.get(canonical).spec.roles
    objects = spec.get("objects") or {}
    if not isinstance(objects, Mapping):
        raise ValidationError(f"{where}.objects", "must be an object {role: object name}", valid=list(roles))
    for role in objects:
        if role not in roles:
            raise ValidationError(
                f"{where}.objects.{role}", f"unknown role for skill {canonical}", valid=list(roles)
            )
    for role in roles:
        if role not in objects:
            raise ValidationError(
                f"{where}.objects.{role}", f"skill {canonical} needs this role", valid=list(roles)
            )
    try:
        records = memory.resolve_objects({str(r): n for r, n in objects.items()})
    except ValidationError as err:
        raise _prefixed(err, i) from None
    given = spec.get("parameters") or {}
    if not isinstance(given, Mapping):
        raise ValidationError(f"{where}.parameters", "must be an object {name: value}")
    parameters = {**memory.get_skill_defaults(canonical), **given}
    name = spec.get("name") or canonical
    if not isinstance(name, str):
        raise ValidationError(f"{where}.name", "must be a string or null")
    try:
        skill = registry.create(
            canonical, {r: object_for_skill(rec) for r, rec in records.items()}, parameters, name=name
        )
    except ValidationError as err:
        raise _prefixed(err, i) from None
    request = SkillRequest(canonical, name, {str(r): str(n) for r, n in objects.items()}, dict(given))
    return request, skill


def prepare_task(
    skills: Any, registry: SkillRegistry, memory: Memory
) -> tuple[list[SkillRequest], list[Skill]]:
    """All skills of a request, validated and instantiated (all or nothing)."""
    if not isinstance(skills, Sequence) or isinstance(skills, str | bytes) or not skills:
        raise ValidationError("skills", "must be a non-empty list of skills")
    if len(skills) > MAX_SKILLS:
        raise ValidationError("skills", f"at most {MAX_SKILLS} skills per task, got {len(skills)}")
    requests: list[SkillRequest] = []
    instances: list[Skill] = []
    for i, spec in enumerate(skills):
        req, skill = prepare_skill(i, spec, registry, memory)
        requests.append(req)
        instances.append(skill)
    return requests, instances


def finite_json(value: Any) -> Any:
    """A copy of a result record with non-finite floats replaced by None (storable JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): finite_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    if hasattr(value, "tolist"):
        return finite_json(value.tolist())
    return value
