"""Learning problem definitions (TOML, see INTERFACES.md) and the trial cost.

Public API
----------
``LearningProblem`` (frozen dataclass): ``name, skill, objects, trials, t_max, scene, cost,
domain, algorithm, seed, population, failure_heuristic, failure_penalty, taxonomy, source``;
mappings are read-only (``MappingProxyType``); ``domain`` maps a parameter to ``(min, max)``
(floats, or tuples of floats for vector parameters). ``problem.to_dict()`` is JSON-ready.
``load_problem(path) -> LearningProblem`` and ``parse_problem(text_or_dict, source="<string>")``
    Unknown keys, wrong types, ``min > max``, ``trials < 1``, an unknown algorithm, ... raise
    ``ValidationError`` whose ``field`` names the key (``problem.trials``,
    ``problem.domain.stiffness``); unreadable files or TOML syntax errors raise ``LearningError``.
``verdicts(result) -> (robot, physics | None)``; ``judged_success(result, problem)``: the
    problem's ``verdict`` (``physics``: the scene's ``context.physics.success`` where the result
    has one, else the robot's ``success``; ``robot``: always the robot's).
``cost_from_result(result, problem) -> (cost, success)``
    From a TaskResult (INTERFACES.md: ``success``, ``state``, ``duration``, ``cost`` terms,
    ``heuristic``). Success: ``sum_k w_k * cost[k]`` (eq. 2.17 without the normalisation of
    the weights, which only scales; ``time`` falls back to ``duration``). Failure (thesis 4.3:
    "learning guided by the heuristic t_max + h"): the time term counts as ``t_max``, other
    terms as measured (0 if absent), plus ``failure_heuristic * heuristic + failure_penalty``.

File layout (extras beyond INTERFACES.md are optional)::

    [problem]
    name = "insert_cylinder"        skill = "insertion"       trials = 130     t_max = 5.0
    objects = { Container = "hole", Approach = "hole_approach" }
    algorithm = "cmaes"   seed = 0   population = 13   taxonomy = "insertion/cylinder"
    [problem.scene]    clearance = 0.0005   ...          # sent with reset_scene per trial
    [problem.cost]     time = 1.0   contact_torque = 0.1 # weights of the cost terms
    [problem.domain]   stiffness = [500.0, 3000.0]      # [min, max], lists for vectors
    [problem.failure]  heuristic = 1.0   penalty = 0.0
    repeats = 1          # scene seeds per proposed point during the search (mean cost told)
    verdict = "physics"  # or "robot": what judges a trial's success
    learn = ["dX_d"]     # widen the skill's learnable set by these (over the skill's domain)
    [problem.validation] top_k = 3   seeds = 20               # the validation stage
                         shrink = [0.5, 0.75]  race = true    # shrunk candidates, racing (below)
    [[problem.setup]]  skill = "grab"   objects = { Object = "key" }   # untimed, before each trial
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, NoReturn

from mios.errors import LearningError, ValidationError
from services.learning.optimizers import OPTIMIZER_NAMES

Bound = float | tuple[float, ...]
_PROBLEM_KEYS = {
    "name", "skill", "objects", "trials", "t_max", "scene", "cost", "domain",
    "algorithm", "seed", "population", "failure", "taxonomy", "validation", "repeats", "verdict",
    "learn", "setup",
}  # fmt: skip
_SETUP_KEYS = {"skill", "objects", "parameters"}
_FAILURE_KEYS = {"heuristic", "penalty"}
_VALIDATION_KEYS = {"top_k", "seeds", "shrink", "race"}
VERDICTS = ("physics", "robot")
_EMPTY: Mapping[str, Any] = MappingProxyType({})


@dataclass(frozen=True)
class LearningProblem:
    name: str
    skill: str
    objects: Mapping[str, str]
    trials: int
    t_max: float
    scene: Mapping[str, Any] = field(default_factory=lambda: _EMPTY)
    cost: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({"time": 1.0}))
    domain: Mapping[str, tuple[Bound, Bound]] = field(default_factory=lambda: _EMPTY)
    algorithm: str = "cmaes"
    seed: int = 0
    population: int | None = None
    failure_heuristic: float = 1.0
    failure_penalty: float = 0.0
    taxonomy: str | None = None
    validation_top_k: int = 3
    validation_seeds: int = 20
    # points x_d + a (x_c - x_d) between the defaults and each learned candidate, validated too
    validation_shrink: tuple[float, ...] = (0.5, 0.75)
    validation_race: bool = True  # drop candidates that can no longer win as seeds come in
    repeats: int = 1
    verdict: str = "physics"
    learn: tuple[str, ...] = ()
    source: str = "<string>"
    # skills run after reset_scene and before every trial, untimed (``[[problem.setup]]``): each
    # ``{"skill", "objects", "parameters"}``, e.g. grab the key before learning its insertion
    setup: tuple[Mapping[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "skill": self.skill,
            "objects": dict(self.objects),
            "trials": self.trials,
            "t_max": self.t_max,
            "scene": {k: list(v) if isinstance(v, tuple) else v for k, v in self.scene.items()},
            "cost": dict(self.cost),
            "domain": {k: [_jsonable(lo), _jsonable(hi)] for k, (lo, hi) in self.domain.items()},
            "algorithm": self.algorithm,
            "seed": self.seed,
            "population": self.population,
            "failure": {"heuristic": self.failure_heuristic, "penalty": self.failure_penalty},
            "taxonomy": self.taxonomy,
            "validation": {
                "top_k": self.validation_top_k,
                "seeds": self.validation_seeds,
                "shrink": list(self.validation_shrink),
                "race": self.validation_race,
            },
            "repeats": self.repeats,
            "verdict": self.verdict,
            "learn": list(self.learn),
            "source": self.source,
            **({"setup": [_setup_dict(s) for s in self.setup]} if self.setup else {}),
        }


def _setup_dict(step: Mapping[str, Any]) -> dict[str, Any]:
    return {"skill": step["skill"], "objects": dict(step["objects"]), "parameters": dict(step["parameters"])}


def _jsonable(v: Bound) -> float | list[float]:
    return list(v) if isinstance(v, tuple) else v


def load_problem(path: str | Path) -> LearningProblem:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise LearningError(f"cannot read problem file {p}: {exc.strerror or exc}", source=str(p)) from exc
    return parse_problem(text, source=str(p))


def parse_problem(data: str | Mapping[str, Any], source: str = "<string>") -> LearningProblem:
    if isinstance(data, str):
        try:
            data = tomllib.loads(data)
        except tomllib.TOMLDecodeError as exc:
            raise LearningError(f"{source}: invalid TOML: {exc}", source=source) from exc
    return _Parser(source).problem(data)


class _Parser:
    def __init__(self, source: str):
        self.source = source

    def fail(self, fld: str, message: str, valid: Any = None) -> ValidationError:
        return ValidationError(fld, f"{message} (in {self.source})", valid=valid, source=self.source)

    def fail_raise(self, fld: str, message: str, valid: Any = None) -> NoReturn:
        raise self.fail(fld, message, valid)

    def table(self, value: Any, fld: str) -> Mapping[str, Any]:
        if not isinstance(value, Mapping):
            self.fail_raise(fld, f"must be a table, got {type(value).__name__}")
        return value

    def text(self, value: Any, fld: str) -> str:
        if not isinstance(value, str) or not value.strip():
            self.fail_raise(fld, f"must be a non-empty string, got {value!r}")
        return str(value)

    def number(self, value: Any, fld: str, minimum: float | None = None, strict: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            self.fail_raise(fld, f"must be a finite number, got {value!r}")
        v = float(value)
        if minimum is not None and (v <= minimum if strict else v < minimum):
            self.fail_raise(fld, f"must be {'>' if strict else '>='} {minimum}, got {v}")
        return v

    def integer(self, value: Any, fld: str, minimum: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail_raise(fld, f"must be an integer, got {value!r}")
        if value < minimum:
            self.fail_raise(fld, f"must be >= {minimum}, got {value}")
        return int(value)

    def bound(self, value: Any, fld: str) -> Bound:
        if isinstance(value, list):
            if not value:
                self.fail_raise(fld, "must not be empty")
            return tuple(self.number(v, f"{fld}[{i}]") for i, v in enumerate(value))
        return self.number(value, fld)

    def problem(self, doc: Mapping[str, Any]) -> LearningProblem:
        for key in doc:
            if key != "problem":
                self.fail_raise(key, "unknown top-level key; everything lives under [problem]", ["problem"])
        if "problem" not in doc:
            self.fail_raise("problem", "the [problem] table is missing")
        t = self.table(doc["problem"], "problem")
        for key in t:
            if key not in _PROBLEM_KEYS:
                self.fail_raise(f"problem.{key}", "unknown key", sorted(_PROBLEM_KEYS))
        for key in ("name", "skill", "objects", "trials", "t_max"):
            if key not in t:
                self.fail_raise(f"problem.{key}", "is required")
        objects = self.table(t["objects"], "problem.objects")
        objs = {
            self.text(k, "problem.objects"): self.text(v, f"problem.objects.{k}") for k, v in objects.items()
        }
        algorithm = self.text(t.get("algorithm", "cmaes"), "problem.algorithm").lower()
        if algorithm not in OPTIMIZER_NAMES:
            self.fail_raise("problem.algorithm", f"unknown algorithm {algorithm!r}", list(OPTIMIZER_NAMES))
        failure = self.table(t.get("failure", {}), "problem.failure")
        for key in failure:
            if key not in _FAILURE_KEYS:
                self.fail_raise(f"problem.failure.{key}", "unknown key", sorted(_FAILURE_KEYS))
        population = t.get("population")
        validation = self.table(t.get("validation", {}), "problem.validation")
        for key in validation:
            if key not in _VALIDATION_KEYS:
                self.fail_raise(f"problem.validation.{key}", "unknown key", sorted(_VALIDATION_KEYS))
        verdict = self.text(t.get("verdict", "physics"), "problem.verdict").lower()
        if verdict not in VERDICTS:
            self.fail_raise("problem.verdict", f"unknown verdict {verdict!r}", list(VERDICTS))
        return LearningProblem(
            name=self.text(t["name"], "problem.name"),
            skill=self.text(t["skill"], "problem.skill"),
            objects=MappingProxyType(objs),
            trials=self.integer(t["trials"], "problem.trials", 1),
            t_max=self.number(t["t_max"], "problem.t_max", 0.0, strict=True),
            scene=MappingProxyType(self.scene(t.get("scene", {}))),
            cost=MappingProxyType(self.cost(t.get("cost", {"time": 1.0}))),
            domain=MappingProxyType(self.domain(t.get("domain", {}))),
            algorithm=algorithm,
            seed=self.integer(t.get("seed", 0), "problem.seed", 0),
            population=None if population is None else self.integer(population, "problem.population", 2),
            failure_heuristic=self.number(failure.get("heuristic", 1.0), "problem.failure.heuristic", 0.0),
            failure_penalty=self.number(failure.get("penalty", 0.0), "problem.failure.penalty", 0.0),
            taxonomy=None if t.get("taxonomy") is None else self.text(t["taxonomy"], "problem.taxonomy"),
            validation_top_k=self.integer(validation.get("top_k", 3), "problem.validation.top_k", 0),
            validation_seeds=self.integer(validation.get("seeds", 20), "problem.validation.seeds", 0),
            validation_shrink=self.shrink(validation.get("shrink", [0.5, 0.75])),
            validation_race=self.boolean(validation.get("race", True), "problem.validation.race"),
            repeats=self.integer(t.get("repeats", 1), "problem.repeats", 1),
            verdict=verdict,
            learn=self.learn(t.get("learn", [])),
            source=self.source,
            setup=self.setup(t.get("setup", [])),
        )

    def shrink(self, value: Any) -> tuple[float, ...]:
        fld = "problem.validation.shrink"
        if not isinstance(value, list):
            self.fail_raise(fld, f"must be a list of numbers in (0, 1), got {value!r}")
        out = []
        for i, v in enumerate(value):
            a = self.number(v, f"{fld}[{i}]")
            if not 0.0 < a < 1.0:
                self.fail_raise(f"{fld}[{i}]", f"must be strictly between 0 and 1, got {a}", "(0, 1)")
            out.append(a)
        if len(set(out)) != len(out):
            self.fail_raise(fld, f"lists a value twice: {out}")
        return tuple(out)

    def boolean(self, value: Any, fld: str) -> bool:
        if not isinstance(value, bool):
            self.fail_raise(fld, f"must be true or false, got {value!r}", [True, False])
        return value

    def learn(self, value: Any) -> tuple[str, ...]:
        if not isinstance(value, list):
            self.fail_raise("problem.learn", f"must be a list of parameter names, got {value!r}")
        names = tuple(self.text(v, f"problem.learn[{i}]") for i, v in enumerate(value))
        if len(set(names)) != len(names):
            self.fail_raise("problem.learn", f"lists a parameter twice: {list(names)}")
        return names

    def setup(self, value: Any) -> tuple[Mapping[str, Any], ...]:
        if not isinstance(value, list):
            self.fail_raise("problem.setup", "must be an array of tables ([[problem.setup]])")
        steps = []
        for i, entry in enumerate(value):
            fld = f"problem.setup[{i}]"
            step = self.table(entry, fld)
            for key in step:
                if key not in _SETUP_KEYS:
                    self.fail_raise(f"{fld}.{key}", "unknown key", sorted(_SETUP_KEYS))
            if "skill" not in step:
                self.fail_raise(f"{fld}.skill", "is required")
            objs = self.table(step.get("objects", {}), f"{fld}.objects")
            params = self.table(step.get("parameters", {}), f"{fld}.parameters")
            steps.append(
                MappingProxyType(
                    {
                        "skill": self.text(step["skill"], f"{fld}.skill"),
                        "objects": MappingProxyType(
                            {
                                self.text(k, f"{fld}.objects"): self.text(v, f"{fld}.objects.{k}")
                                for k, v in objs.items()
                            }
                        ),
                        "parameters": MappingProxyType(dict(params)),
                    }
                )
            )
        return tuple(steps)

    def scene(self, value: Any) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k, v in self.table(value, "problem.scene").items():
            fld = f"problem.scene.{k}"
            if isinstance(v, bool | str):
                out[k] = v
            elif isinstance(v, list):
                out[k] = tuple(self.number(x, f"{fld}[{i}]") for i, x in enumerate(v))
            elif isinstance(v, int | float):
                out[k] = v if isinstance(v, int) else self.number(v, fld)
            else:
                self.fail_raise(fld, f"must be a number, string, boolean or list of numbers, got {v!r}")
        return out

    def cost(self, value: Any) -> dict[str, float]:
        weights = {
            k: self.number(v, f"problem.cost.{k}", 0.0) for k, v in self.table(value, "problem.cost").items()
        }
        if not any(w > 0 for w in weights.values()):
            self.fail_raise("problem.cost", "needs at least one positive weight", "e.g. time = 1.0")
        return weights

    def domain(self, value: Any) -> dict[str, tuple[Bound, Bound]]:
        out: dict[str, tuple[Bound, Bound]] = {}
        for k, v in self.table(value, "problem.domain").items():
            fld = f"problem.domain.{k}"
            if not isinstance(v, list) or len(v) != 2:
                self.fail_raise(fld, f"must be [min, max], got {v!r}")
            lo, hi = self.bound(v[0], f"{fld}[0]"), self.bound(v[1], f"{fld}[1]")
            if isinstance(lo, tuple) and isinstance(hi, tuple) and len(lo) != len(hi):
                self.fail_raise(fld, f"min has {len(lo)} components, max {len(hi)}")
            n = max(len(b) if isinstance(b, tuple) else 1 for b in (lo, hi))
            lo_v = lo if isinstance(lo, tuple) else (lo,) * n
            hi_v = hi if isinstance(hi, tuple) else (hi,) * n
            for i, (a, b) in enumerate(zip(lo_v, hi_v, strict=True)):
                if a > b:
                    self.fail_raise(fld, f"min > max{f' in component {i}' if n > 1 else ''}: {a} > {b}")
            out[k] = (lo, hi)
        return out


def _term(value: Any, fld: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise LearningError(f"task result: {fld} must be a finite number, got {value!r}", field=fld)
    return float(value)


def verdicts(result: Mapping[str, Any]) -> tuple[bool, bool | None]:
    """``(robot, physics)``: the robot's own ``success`` and the scene's ``context.physics.success``
    (``None`` where the result carries no physics verdict, e.g. a real robot)."""
    if not isinstance(result, Mapping):
        raise LearningError("task result must be a JSON object", field="result")
    if result.get("state") == "running":
        raise LearningError("task result is still running: wait for the task to finish", field="state")
    if not isinstance(result.get("success"), bool):
        raise LearningError("task result has no boolean 'success'", field="success")
    ctx = result.get("context")
    phys = ctx.get("physics") if isinstance(ctx, Mapping) else None
    verdict = phys.get("success") if isinstance(phys, Mapping) else None
    if verdict is not None and not isinstance(verdict, bool):
        raise LearningError(
            f"task result: context.physics.success must be a boolean, got {verdict!r}",
            field="context.physics.success",
        )
    return bool(result["success"]), verdict


def judged_success(result: Mapping[str, Any], problem: LearningProblem) -> bool:
    """The trial's success as the problem judges it (``verdict``: physics where there is one)."""
    robot, physics = verdicts(result)
    return physics if problem.verdict == "physics" and physics is not None else robot


def cost_from_result(result: Mapping[str, Any], problem: LearningProblem) -> tuple[float, bool]:
    """The trial's cost (minimised) and success flag from a TaskResult."""
    success = judged_success(result, problem)
    terms = result.get("cost") or {}
    if not isinstance(terms, Mapping):
        raise LearningError("task result: 'cost' must be an object of cost terms", field="cost")
    total = 0.0
    for name, weight in problem.cost.items():
        if name == "time" and not success:
            value = problem.t_max
        elif name in terms and terms[name] is not None:
            value = _term(terms[name], f"cost.{name}")
        elif name == "time" and result.get("duration") is not None:
            value = _term(result["duration"], "duration")
        elif success:
            raise LearningError(
                f"task result has no cost term {name!r} weighted by the problem", field=f"cost.{name}"
            )
        else:
            value = 0.0
        total += weight * value
    if not success:
        h = result.get("heuristic")
        total += problem.failure_heuristic * (0.0 if h is None else abs(_term(h, "heuristic")))
        total += problem.failure_penalty
    return total, success
