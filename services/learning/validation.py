"""The validation stage: the search's best candidates and the skill's defaults on fresh scene seeds.

Every trial of a search sees its own random scene, so the lowest cost of 130 trials is mostly a
lucky draw (the winner's curse). After the search budget the experiment therefore re-runs a few
*distinct* candidates and the defaults, each on the same ``seeds`` fresh scene seeds (seed stream 1,
never used by a search trial; the same seeds for every candidate, so they are compared on equal
scenes), spread over the fleet by the same engine as the search (:class:`ValidationEngine`: a
killed or hung agent's run goes to another agent, and a learner stopped mid-way resumes the stage).
It then recommends the candidate with the best validated result - success first (the Wilson lower
bound of its success rate), then mean cost - and the defaults whenever no candidate beats them.

Candidates (:func:`select_candidates`), ``top_k`` in all, in this order, each at least
``min_distance`` (normalised space, Chebyshev) from the ones before:

1. the optimiser's own answer (:meth:`Optimizer.recommend`: CMA-ES's mean, PSP's and HiREPS's
   best mixture component mean), which averages over many scenes rather than trusting one;
2. then search points ranked by a *smoothed* cost: the kernel-weighted mean cost of all search
   trials around the point (Gaussian kernel, bandwidth ``bandwidth``), so a point is ranked by
   its neighbourhood's results as well as its own lucky or unlucky scene.

Shrunk candidates (:func:`shrink_candidates`, ``[problem.validation] shrink``): for each of
those and each ``a`` the point ``x_d + a (x_c - x_d)`` on the segment from the defaults ``x_d``
(the reliable incumbent) to the candidate ``x_c`` (normalised space), source ``"shrunk"``: a fast
candidate that fails on some scenes often has a point part-way back to the defaults that keeps
most of the speed and none of the failures; which one, only validation can tell.

Racing (:func:`rungs`, :func:`race`, ``race = true``): the seeds come in rungs (a quarter, half,
all of ``seeds``; the same seed indices for every candidate). After each rung but the last a
candidate that failed more often than the defaults so far is dropped (it can only still win if
the defaults fail later); from the second rung on, of the rest only the better half by
:func:`choose`'s order goes on (not after the first: on a quarter of the seeds that order is
mostly speed, and the fastest candidates are the ones that fail on some scenes, so a slower,
reliable shrunk point must get the seeds to show it). The defaults run every seed. Only
candidates that ran every seed can be recommended.

Public API
----------
``wilson(successes, n, z=1.96) -> (lo, hi)`` the Wilson score interval (95 % for z = 1.96).
``run_stats(runs) -> dict`` ``{n, successes, success_rate, ci95, mean_time, mean_cost}`` of
    validation run documents (``mean_time`` over the successful runs, ``None`` without any).
``Candidate`` (frozen): ``label, source ("defaults"|"optimizer"|"search"), parameters, x, search``.
``select_candidates(trials, space, optimizer, top_k) -> list[Candidate]`` (defaults not included).
``shrink_candidates(candidates, space, alphas, min_distance) -> list[Candidate]`` the shrunk ones.
``validation_plan(candidates, seeds, seed, indices=None, start=0) -> list[dict]`` one entry per run
    (candidate index, parameters, scene seed) for seed indices ``start..seeds-1`` of the candidates
    ``indices`` (default all), candidates interleaved so that every one gets its seeds early.
``rungs(seeds, race) -> list[int]`` the cumulative seed counts of the rungs.
``race(stats, alive, defaults_index, halve=True) -> list[int]`` the candidates going on.
``choose(stats, defaults_index) -> int`` index of the recommended candidate.
``ValidationEngine(problem, store, key, agents, plan, config, stop, on_run)``: ``run()``.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mios.errors import ValidationError
from services.learning.agents import Agent
from services.learning.engine import Engine, EngineConfig, trial_seed
from services.learning.optimizers import Optimizer
from services.learning.problem import LearningProblem
from services.learning.space import ParameterSpace
from services.learning.store import ExperimentStore

VALIDATION_STREAM = 1  # scene-seed stream of validation runs (search trials use stream 0)
Z95 = 1.959963984540054


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion; ``(0, 1)`` for ``n == 0``."""
    if n < 0 or successes < 0 or successes > n:
        raise ValidationError("successes", f"need 0 <= successes <= n, got {successes} of {n}")
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact at the ends (no rounding past p)
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return lo, hi


def run_stats(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    done = [r for r in runs if r.get("status", "done") == "done"]
    ok = [r for r in done if r["success"]]
    n, k = len(done), len(ok)
    lo, hi = wilson(k, n)
    times = [float(r["duration"]) for r in ok if r.get("duration") is not None]
    return {
        "n": n,
        "successes": k,
        "success_rate": k / n if n else None,
        "ci95": [round(lo, 4), round(hi, 4)],
        "mean_time": float(np.mean(times)) if times else None,
        "mean_cost": float(np.mean([float(r["cost"]) for r in done])) if done else None,
    }


@dataclass(frozen=True)
class Candidate:
    label: str
    source: str  # "defaults" | "optimizer" | "search"
    parameters: Mapping[str, Any]
    x: tuple[float, ...] | None = None
    search: Mapping[str, Any] = field(default_factory=dict)  # the search's evidence for it

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "source": self.source,
            "parameters": dict(self.parameters),
            "x": None if self.x is None else list(self.x),
            "search": dict(self.search),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Candidate:
        x = d.get("x")
        return cls(
            str(d["label"]),
            str(d["source"]),
            dict(d["parameters"]),
            None if x is None else tuple(float(v) for v in x),
            dict(d.get("search") or {}),
        )


def select_candidates(
    trials: Sequence[Mapping[str, Any]],
    space: ParameterSpace,
    optimizer: Optimizer | None,
    top_k: int,
    bandwidth: float = 0.1,
    min_distance: float = 0.02,
) -> list[Candidate]:
    done = [t for t in trials if t.get("status", "done") == "done" and t.get("x") is not None]
    out: list[Candidate] = []

    def distinct(x: np.ndarray) -> bool:
        return all(np.max(np.abs(x - np.asarray(c.x))) >= min_distance for c in out if c.x is not None)

    rec = optimizer.recommend() if optimizer is not None and top_k > 0 else None
    if rec is not None:
        x = space.clip(rec)
        out.append(Candidate(f"{optimizer.name} answer", "optimizer",  # type: ignore[union-attr]
                             space.to_params(x), tuple(float(v) for v in x)))  # fmt: skip
    if not done or len(out) >= top_k:
        return out[:top_k]
    # one entry per distinct point (repeats of a point are pooled)
    points: dict[bytes, list[Mapping[str, Any]]] = {}
    for t in done:
        points.setdefault(np.asarray(t["x"], dtype=float).tobytes(), []).append(t)
    keys = list(points)
    X = np.array([np.frombuffer(k) for k in keys])
    runs = [points[k] for k in keys]
    own = np.array([np.mean([float(t["cost"]) for t in r]) for r in runs])
    all_X = np.array([np.asarray(t["x"], dtype=float) for t in done])
    all_c = np.array([float(t["cost"]) for t in done])
    d2 = ((X[:, None, :] - all_X[None, :, :]) ** 2).sum(axis=2) / max(X.shape[1], 1)
    w = np.exp(-0.5 * d2 / bandwidth**2)
    smooth = (w @ all_c) / w.sum(axis=1)
    ok = np.array([all(bool(t["success"]) for t in r) for r in runs])
    order = np.lexsort((smooth, ~ok))  # points whose runs all succeeded first, by smoothed cost
    for i in order:
        if len(out) >= top_k:
            break
        x = X[i]
        if not distinct(x):
            continue
        r = runs[i]
        out.append(
            Candidate(
                f"trial {min(int(t['id']) for t in r)}",
                "search",
                dict(r[0]["parameters"]),
                tuple(float(v) for v in x),
                {
                    "runs": len(r),
                    "successes": sum(bool(t["success"]) for t in r),
                    "mean_cost": float(own[i]),
                    "smoothed_cost": float(smooth[i]),
                },
            )
        )
    return out


def shrink_candidates(
    candidates: Sequence[Candidate],
    space: ParameterSpace,
    alphas: Sequence[float],
    min_distance: float = 0.02,
) -> list[Candidate]:
    """Points on the segment from the defaults to each candidate, ``x_d + a (x_c - x_d)`` for every
    ``a`` in ``alphas``; each at least ``min_distance`` from the defaults, the candidates and the
    shrunk points before it (a candidate next to the defaults has no shrunk points)."""
    for a in alphas:
        if not 0.0 < float(a) < 1.0:
            raise ValidationError("shrink", f"must be strictly between 0 and 1, got {a}", valid="(0, 1)")
    x_d = np.asarray(space.default_x(), dtype=float)
    taken = [x_d, *(np.asarray(c.x, dtype=float) for c in candidates if c.x is not None)]
    out: list[Candidate] = []
    for c in candidates:
        if c.x is None:
            continue
        x_c = np.asarray(c.x, dtype=float)
        for a in alphas:
            x = space.clip(x_d + float(a) * (x_c - x_d))
            if any(np.max(np.abs(x - t)) < min_distance for t in taken):
                continue
            taken.append(x)
            label = f"{c.label} x{float(a):g}"
            xs = tuple(float(v) for v in x)
            search = {"from": c.label, "alpha": float(a)}
            out.append(Candidate(label, "shrunk", space.to_params(x), xs, search))
    return out


def validation_plan(
    candidates: Sequence[Candidate],
    seeds: int,
    seed: int,
    indices: Sequence[int] | None = None,
    start: int = 0,
) -> list[dict[str, Any]]:
    idx = range(len(candidates)) if indices is None else indices
    out = []
    for j in range(start, seeds):
        s = trial_seed(seed, j, stream=VALIDATION_STREAM)
        for c in idx:
            cand = candidates[c]
            out.append({"candidate": c, "label": cand.label, "parameters": dict(cand.parameters),
                        "seed": s, "seed_index": j})  # fmt: skip
    return out


def rungs(seeds: int, race: bool) -> list[int]:
    """Cumulative seeds per rung: ``[ceil(s/4), ceil(s/2), s]`` when racing ``s >= 4`` seeds."""
    if not race or seeds < 4:
        return [seeds]
    return sorted({-(-seeds // 4), -(-seeds // 2), seeds})


def race(
    stats: Sequence[Mapping[str, Any]], alive: Sequence[int], defaults_index: int, halve: bool = True
) -> list[int]:
    """The candidates of ``alive`` that go on after a rung (every one ran the same seeds): the
    defaults, and of the others those that failed no more often than the defaults; with
    ``halve`` only the better half of them (rounded up) by :func:`choose`'s order."""
    fails = {i: int(stats[i]["n"]) - int(stats[i]["successes"]) for i in alive}
    limit = fails[defaults_index]
    rest = sorted((i for i in alive if i != defaults_index and fails[i] <= limit),
                  key=lambda i: (_key(stats[i]), i))  # fmt: skip
    keep = rest[: -(-len(rest) // 2)] if halve else rest
    return sorted([defaults_index, *keep])


def _key(stats: Mapping[str, Any]) -> tuple[float, float]:
    lo = float(stats["ci95"][0]) if stats["n"] else -1.0
    cost = stats["mean_cost"] if stats["mean_cost"] is not None else math.inf
    return (-round(lo, 9), float(cost))


def choose(stats: Sequence[Mapping[str, Any]], defaults_index: int) -> int:
    """The candidate with the highest Wilson lower bound, then the lowest mean cost; the defaults
    unless a candidate is strictly better than them by that order. Only candidates that ran as
    many seeds as the defaults (not dropped by :func:`race`) count."""
    n = stats[defaults_index]["n"]
    full = [i for i in range(len(stats)) if stats[i]["n"] == n]
    best = min(full, key=lambda i: (_key(stats[i]), i != defaults_index))
    return best if _key(stats[best]) < _key(stats[defaults_index]) else defaults_index


class ValidationEngine(Engine):
    """The engine running a fixed plan of validation runs instead of an optimiser's proposals.

    Everything about agents (one worker each, retries elsewhere on failure or a hung lease,
    probing, resuming from the store under its own key) is the search engine's."""

    def __init__(
        self,
        problem: LearningProblem,
        store: ExperimentStore,
        key: str,
        agents: Sequence[Agent],
        plan: Sequence[Mapping[str, Any]],
        config: EngineConfig | None = None,
        stop: threading.Event | None = None,
        on_run: Callable[[dict[str, Any], Engine], None] | None = None,
        fixed_parameters: Mapping[str, Any] | None = None,
    ):
        self.plan = list(plan)
        super().__init__(
            problem, None, None, store, key, agents, 0, len(self.plan),  # type: ignore[arg-type]
            config=config, on_trial=on_run, stop=stop, fixed_parameters=dict(fixed_parameters or {}),
        )  # fmt: skip
        self.repeats = 1

    def _save_state(self) -> None:
        self.store.put("state", self.key, {"next_id": self.next_id, "told": self.told, "optimizer": None})

    def _fill(self) -> None:
        free = self.healthy_agents - self._in_flight()
        first = self.next_id
        while free > 0 and self.next_id < self.trials:
            tid = self.next_id
            self.next_id += 1
            free -= 1
            p = self.plan[tid]
            self._new_doc(tid, None, dict(p["parameters"]), int(p["seed"]), candidate=int(p["candidate"]),
                          label=str(p["label"]), seed_index=int(p["seed_index"]))  # fmt: skip
        if self.next_id > first:
            self._save_state()
            for tid in range(first, self.next_id):
                self._enqueue(tid)

    def _tell_ready(self, save: bool) -> None:
        before = self.told
        while self.told in self.docs and self.docs[self.told]["status"] == "done":
            self.told += 1
        if save and self.told != before:
            self._save_state()
