"""The knowledge base (thesis Sec. 3.2.6): outcomes of finished experiments and priors from them.

Each finished experiment leaves one record in the store's ``knowledge`` collection: its problem
signature (skill, scene parameters, learned parameter names, taxonomy class), the parameter space,
the best trial, and the transfer prior of its successful trials (clustered, best cluster's
log-weighted mean, eq. 4.3/4.4 in :mod:`services.learning.prior`) in that experiment's own
normalised space. A new experiment with ``--prior auto`` takes the prior of the most similar
record (same skill; closest scene and parameters; same taxonomy class preferred) and maps it into
its own space through the skill's parameter names, so a different domain still transfers.

Public API
----------
``KnowledgeBase(store)``
    ``record(key, problem, space, trials) -> dict | None``: store the outcome (``None`` when no
    trial succeeded: nothing to transfer); ``records()``; ``prior_for(problem, space, exclude=())
    -> PriorChoice | None``.
``PriorChoice`` (frozen): ``prior`` (a ``Prior`` in the target space), ``source`` (experiment key),
    ``similarity`` (0..1], ``distance``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mios.errors import LearningError
from services.learning.optimizers import Prior
from services.learning.prior import ProblemSignature, map_point, problem_distance, transfer_prior
from services.learning.problem import LearningProblem
from services.learning.space import ParameterSpace
from services.learning.store import ExperimentStore


@dataclass(frozen=True)
class PriorChoice:
    prior: Prior
    source: str
    similarity: float
    distance: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "similarity": self.similarity,
            "distance": self.distance,
            "prior": self.prior.to_dict(),
        }


class KnowledgeBase:
    def __init__(self, store: ExperimentStore):
        self.store = store

    def records(self) -> list[dict[str, Any]]:
        return self.store.find("knowledge")

    def record(
        self, key: str, problem: LearningProblem, space: ParameterSpace, trials: Sequence[dict[str, Any]]
    ) -> dict[str, Any] | None:
        done = [t for t in trials if t.get("status") == "done"]
        xs = np.array([t["x"] for t in done], dtype=float).reshape(len(done), space.dim)
        costs = np.array([t["cost"] for t in done], dtype=float)
        ok = np.array([bool(t["success"]) for t in done], dtype=bool)
        if not ok.any():
            return None
        tp = transfer_prior(xs, costs, ok)
        best = min((t for t in done if t["success"]), key=lambda t: t["cost"])
        doc = {
            "experiment": key,
            "problem": problem.name,
            "skill": problem.skill,
            "scene": dict(problem.scene),
            "taxonomy": problem.taxonomy,
            "signature": ProblemSignature.from_problem(problem, space).to_dict(),
            "space": space.to_dict(),
            "trials": len(done),
            "successes": int(ok.sum()),
            "best": {"trial": best["id"], "cost": best["cost"], "parameters": best["parameters"]},
            "prior": tp.prior.to_dict(),
            "cluster_size": tp.cluster_size,
            "cluster_cost": tp.cluster_cost,
            "recorded_at": time.time(),
        }
        self.store.put("knowledge", key, doc)
        return doc

    def prior_for(
        self, problem: LearningProblem, space: ParameterSpace, exclude: Iterable[str] = ()
    ) -> PriorChoice | None:
        target = ProblemSignature.from_problem(problem, space)
        skip = set(exclude)
        best: tuple[float, dict[str, Any]] | None = None
        for rec in self.records():
            if rec.get("experiment") in skip:
                continue
            try:
                sig = ProblemSignature.from_dict(rec["signature"])
            except (KeyError, TypeError) as exc:
                raise LearningError(f"corrupt knowledge record {rec.get('experiment')!r}: {exc!r}") from exc
            d = problem_distance(target, sig)
            if np.isfinite(d) and (best is None or d < best[0]):
                best = (d, rec)
        if best is None:
            return None
        d, rec = best
        source = ParameterSpace.from_dict(rec["space"])
        src_prior = Prior.from_dict(rec["prior"])
        if src_prior is None or src_prior.mean is None:
            return None
        mean = tuple(float(v) for v in map_point(src_prior.mean, source, space))
        points = tuple(tuple(float(v) for v in map_point(p, source, space)) for p in src_prior.points)
        prior = Prior(mean=mean, sigma=src_prior.sigma, points=points)
        prior.check(space.dim)
        return PriorChoice(prior=prior, source=str(rec["experiment"]), similarity=1.0 / (1.0 + d), distance=d)
