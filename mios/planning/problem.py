"""The assembly-planning input (INTERFACES.md, "Assembly planning"): parsed and validated.

:func:`parse_problem` turns the JSON object of a plan file into a frozen :class:`AssemblyProblem`.
Every defect raises :class:`~mios.errors.ValidationError` whose ``field`` is the JSON path of the
offending value (``actions[2].inputs[1]``, ``cost.r1.a4`` …) and whose ``valid`` says what would have
been accepted. Nothing here does I/O except :func:`load_problem`, which reads the file.

Semantics fixed here where INTERFACES.md is silent:

- an action has one or more ``inputs`` (the thesis's AND/OR edges join two; more are allowed, and a
  one-input action is a processing step on an item). Inputs are distinct and their part sets are
  pairwise disjoint; the output's part set is their union. An output produced by several actions
  must have the same part set from each. The item graph must be acyclic.
- ``cost[agent]`` must exist for every agent; an action missing from an agent's row is the same as
  ``null`` (the agent cannot do it). Costs are finite numbers ≥ 0.
- ``reach`` lists the atomic parts an agent can take itself (absent = all). A part in *nobody's*
  reach cannot be handed over by anyone: a plan that needs it is impossible.
- ``tasks[action]`` is the ``start_task`` request for a daemon (``{"skills": [...]}``, optionally
  ``queue``); only ``--execute`` needs it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mios.errors import ValidationError

TOP_KEYS = (
    "parts",
    "actions",
    "goal",
    "agents",
    "cost",
    "hand_over",
    "reach",
    "tasks",
    "name",
    "description",
    "notes",
)
ACTION_KEYS = ("name", "inputs", "output", "description")
TASK_KEYS = ("skills", "queue")


@dataclass(frozen=True)
class Action:
    name: str
    inputs: tuple[str, ...]
    output: str
    description: str = ""


@dataclass(frozen=True)
class AssemblyProblem:
    """One validated plan file. ``cost[agent][action]`` is ``None`` where the agent cannot act."""

    parts: tuple[str, ...]
    actions: tuple[Action, ...]
    goal: str
    agents: tuple[str, ...]
    cost: dict[str, dict[str, float | None]]
    hand_over: float = 0.0
    reach: dict[str, frozenset[str]] | None = None  # agent → parts; agents absent reach everything
    tasks: dict[str, dict[str, Any]] | None = None
    name: str = ""
    description: str = ""

    def action(self, name: str) -> Action:
        for a in self.actions:
            if a.name == name:
                return a
        raise KeyError(name)

    def reaches(self, agent: str, part: str) -> bool:
        if self.reach is None or agent not in self.reach:
            return True
        return part in self.reach[agent]

    def part_sets(self) -> dict[str, frozenset[str]]:
        """The atomic parts of every item (parts and action outputs)."""
        return _part_sets(self.parts, self.actions)


def _names(value: Any, field: str, what: str) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise ValidationError(field, f"must be a non-empty list of {what} names", valid='["name", …]')
    out: list[str] = []
    for i, v in enumerate(value):
        if not isinstance(v, str) or not v.strip():
            raise ValidationError(f"{field}[{i}]", f"must be a non-empty string, got {v!r}")
        if v in out:
            raise ValidationError(f"{field}[{i}]", f"duplicate name {v!r}")
        out.append(v)
    return tuple(out)


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
        raise ValidationError(field, f"must be a finite number ≥ 0, got {value!r}", valid="number ≥ 0")
    return float(value)


def _unknown_keys(obj: dict[str, Any], allowed: tuple[str, ...], field: str) -> None:
    for k in obj:
        if k not in allowed:
            key = str(k)
            where = f"{field}.{key}" if field else (key or "(file)")  # an empty key: name its parent
            raise ValidationError(where, f"unknown key {key!r}", valid=list(allowed))


def _part_sets(parts: tuple[str, ...], actions: tuple[Action, ...]) -> dict[str, frozenset[str]]:
    """Part sets in topological order (Kahn); raises ``_Inconsistent(k)`` when action k builds its
    output from other parts than another action does, ``_Cycle(k)`` when action k lies on a cycle."""
    sets: dict[str, frozenset[str]] = {p: frozenset((p,)) for p in parts}
    missing = [len(set(a.inputs)) for a in actions]
    users: dict[str, list[int]] = {}
    for k, a in enumerate(actions):
        for i in set(a.inputs):
            users.setdefault(i, []).append(k)
    ready = [k for k, n in enumerate(missing) if n == 0]
    for p in parts:
        for k in users.get(p, []):
            missing[k] -= 1
            if missing[k] == 0:
                ready.append(k)
    done = 0
    setter: dict[str, int] = {}
    while ready:
        k = ready.pop()
        done += 1
        a = actions[k]
        union = frozenset().union(*(sets[i] for i in a.inputs))
        known = sets.get(a.output)
        if known is not None:
            if known != union:
                raise _Inconsistent(max(k, setter.get(a.output, k)))  # the later definition
            continue
        sets[a.output] = union
        setter[a.output] = k
        for u in users.get(a.output, []):
            missing[u] -= 1
            if missing[u] == 0:
                ready.append(u)
    if done < len(actions):
        raise _Cycle(next(k for k, n in enumerate(missing) if n > 0))
    # a one-input action keeps its part set, so a loop of items (A → B → A) passes the count
    # above; Kahn's algorithm on the item graph (edge input → output) finds it
    indeg: dict[str, int] = dict.fromkeys(sets, 0)
    out_edges: dict[str, list[tuple[str, int]]] = {}
    for k, a in enumerate(actions):
        for i in set(a.inputs):
            out_edges.setdefault(i, []).append((a.output, k))
            indeg[a.output] += 1
    queue = [i for i, n in indeg.items() if n == 0]
    seen = 0
    while queue:
        i = queue.pop()
        seen += 1
        for o, _k in out_edges.get(i, []):
            indeg[o] -= 1
            if indeg[o] == 0:
                queue.append(o)
    if seen < len(indeg):
        on_cycle = {i for i, n in indeg.items() if n > 0}
        raise _Cycle(
            next(k for k, a in enumerate(actions) if a.output in on_cycle and set(a.inputs) & on_cycle)
        )
    return sets


class _Inconsistent(Exception):
    def __init__(self, k: int) -> None:
        self.k = k


class _Cycle(Exception):
    def __init__(self, k: int) -> None:
        self.k = k


def parse_problem(data: Any) -> AssemblyProblem:
    """Validate a plan file's JSON object (see the module docstring); raises ValidationError."""
    if not isinstance(data, dict):
        raise ValidationError(
            "(file)", f"must be a JSON object, got {type(data).__name__}", valid=list(TOP_KEYS)
        )
    _unknown_keys(data, TOP_KEYS, "")
    for key in ("parts", "actions", "goal", "agents", "cost"):
        if key not in data:
            raise ValidationError(key, "missing (required)", valid=list(TOP_KEYS[:5]))
    parts = _names(data["parts"], "parts", "atomic part")
    agents = _names(data["agents"], "agents", "agent")

    raw_actions = data["actions"]
    if not isinstance(raw_actions, list) or not raw_actions:
        raise ValidationError("actions", "must be a non-empty list of {name, inputs, output}")
    actions: list[Action] = []
    names: set[str] = set()
    outputs: set[str] = set()
    for k, ra in enumerate(raw_actions):
        f = f"actions[{k}]"
        if not isinstance(ra, dict):
            raise ValidationError(f, "must be an object {name, inputs, output}", valid=list(ACTION_KEYS))
        _unknown_keys(ra, ACTION_KEYS, f)
        for key in ("name", "inputs", "output"):
            if key not in ra:
                raise ValidationError(f"{f}.{key}", "missing (required)", valid=list(ACTION_KEYS[:3]))
        name = ra["name"]
        if not isinstance(name, str) or not name.strip():
            raise ValidationError(f"{f}.name", f"must be a non-empty string, got {name!r}")
        if name in names:
            raise ValidationError(f"{f}.name", f"duplicate action name {name!r}")
        names.add(name)
        inputs = _names(ra["inputs"], f"{f}.inputs", "item")
        output = ra["output"]
        if not isinstance(output, str) or not output.strip():
            raise ValidationError(f"{f}.output", f"must be a non-empty string, got {output!r}")
        if output in parts:
            raise ValidationError(
                f"{f}.output", f"{output!r} is an atomic part; an output must be a new item"
            )
        if output in inputs:
            raise ValidationError(f"{f}.output", f"{output!r} is also an input of the same action")
        desc = ra.get("description", "")
        if not isinstance(desc, str):
            raise ValidationError(f"{f}.description", "must be a string")
        outputs.add(output)
        actions.append(Action(name, inputs, output, desc))
    items = set(parts) | outputs
    for k, a in enumerate(actions):
        for j, i in enumerate(a.inputs):
            if i not in items:
                raise ValidationError(
                    f"actions[{k}].inputs[{j}]",
                    f"unknown item {i!r}: neither a part nor any action's output",
                    valid=sorted(items),
                )
    action_t = tuple(actions)
    try:
        sets = _part_sets(parts, action_t)
    except _Inconsistent as exc:
        raise ValidationError(
            f"actions[{exc.k}].output",
            f"{action_t[exc.k].output!r} is built from other parts here than by another action",
        ) from None
    except _Cycle as exc:
        raise ValidationError(
            f"actions[{exc.k}]",
            f"{action_t[exc.k].name!r} lies on a cycle of items: its inputs can never all be built first",
        ) from None
    for k, a in enumerate(action_t):
        seen: set[str] = set()
        for j, i in enumerate(a.inputs):
            if sets[i] & seen:
                raise ValidationError(
                    f"actions[{k}].inputs[{j}]",
                    f"{i!r} shares parts {sorted(sets[i] & seen)} with another input of {a.name!r}; "
                    "the inputs of an action must be disjoint",
                )
            seen |= sets[i]

    goal = data["goal"]
    if not isinstance(goal, str) or goal not in items:
        raise ValidationError(
            "goal", f"must name a part or an action's output, got {goal!r}", valid=sorted(items)
        )

    raw_cost = data["cost"]
    if not isinstance(raw_cost, dict):
        raise ValidationError("cost", "must be an object {agent: {action: cost or null}}")
    cost: dict[str, dict[str, float | None]] = {}
    for agent, row in raw_cost.items():
        if agent not in agents:
            raise ValidationError(f"cost.{agent}", "unknown agent", valid=list(agents))
        if not isinstance(row, dict):
            raise ValidationError(f"cost.{agent}", "must be an object {action: cost or null}")
        crow: dict[str, float | None] = {}
        for act, c in row.items():
            if act not in names:
                raise ValidationError(
                    f"cost.{agent}.{act}", "unknown action", valid=[a.name for a in action_t]
                )
            crow[act] = None if c is None else _number(c, f"cost.{agent}.{act}")
        cost[agent] = {a.name: crow.get(a.name) for a in action_t}
    for agent in agents:
        if agent not in cost:
            raise ValidationError(
                f"cost.{agent}", "missing: every agent needs a cost row", valid=list(agents)
            )

    hand_over = _number(data.get("hand_over", 0.0), "hand_over")

    reach: dict[str, frozenset[str]] | None = None
    if "reach" in data:
        raw_reach = data["reach"]
        if not isinstance(raw_reach, dict):
            raise ValidationError("reach", "must be an object {agent: [parts]}")
        reach = {}
        for agent, plist in raw_reach.items():
            if agent not in agents:
                raise ValidationError(f"reach.{agent}", "unknown agent", valid=list(agents))
            if not isinstance(plist, list):
                raise ValidationError(
                    f"reach.{agent}", "must be a list of atomic part names", valid=list(parts)
                )
            for j, p in enumerate(plist):
                if p not in parts:
                    raise ValidationError(f"reach.{agent}[{j}]", f"unknown part {p!r}", valid=list(parts))
            reach[agent] = frozenset(plist)

    tasks: dict[str, dict[str, Any]] | None = None
    if "tasks" in data:
        tasks = _parse_tasks(data["tasks"], names)

    name = data.get("name", "")
    desc = data.get("description", "")
    if not isinstance(name, str):
        raise ValidationError("name", "must be a string")
    if not isinstance(desc, str):
        raise ValidationError("description", "must be a string")
    notes = data.get("notes", [])
    if not isinstance(notes, str) and not (
        isinstance(notes, list) and all(isinstance(n, str) for n in notes)
    ):
        raise ValidationError("notes", "must be a string or a list of strings")
    return AssemblyProblem(parts, action_t, goal, agents, cost, hand_over, reach, tasks, name, desc)


def _parse_tasks(raw: Any, names: set[str]) -> dict[str, dict[str, Any]]:
    if not isinstance(raw, dict):
        raise ValidationError("tasks", 'must be an object {action: {"skills": [...]}}')
    tasks: dict[str, dict[str, Any]] = {}
    for act, task in raw.items():
        f = f"tasks.{act}"
        if act not in names:
            raise ValidationError(f, "unknown action", valid=sorted(names))
        if not isinstance(task, dict):
            raise ValidationError(f, 'must be a start_task request {"skills": [...]}')
        _unknown_keys(task, TASK_KEYS, f)
        skills = task.get("skills")
        if not isinstance(skills, list) or not skills:
            raise ValidationError(f"{f}.skills", "must be a non-empty list of {skill, objects?, parameters?}")
        for j, s in enumerate(skills):
            if not isinstance(s, dict) or not isinstance(s.get("skill"), str) or not s["skill"]:
                raise ValidationError(f"{f}.skills[{j}]", 'must be an object with a string "skill"')
        if "queue" in task and not isinstance(task["queue"], bool):
            raise ValidationError(f"{f}.queue", "must be true or false")
        tasks[act] = task
    return tasks


def load_problem(path: str | Path) -> AssemblyProblem:
    """Read and validate a plan file (JSON)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ValidationError("(file)", f"cannot read {p}: {exc.strerror or exc}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValidationError(
            "(file)", f"{p} is not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    return parse_problem(data)
