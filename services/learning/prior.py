"""Knowledge-base transfer maths: priors from earlier experiments (thesis Sec. 4.2.3.4).

No database here: callers pass the trials of an earlier experiment and get a
:class:`~services.learning.optimizers.base.Prior` for the next one.

Public API
----------
``log_weights(n) -> np.ndarray``
    eq. 4.4: ``w_i = (ln(n + 0.5) - ln i) / sum_j (ln(n + 0.5) - ln j)``, ``i = 1`` the best.
``weighted_mean(xs, costs) -> np.ndarray``
    eq. 4.3: ``theta* = sum_i w_i theta_i`` with the points ranked by cost.
``cluster_successes(xs, costs, successes, distance_threshold=0.25) -> list[np.ndarray]``
    indices of the successful trials per cluster (average-linkage agglomerative clustering in
    normalised space), best cluster (lowest mean cost among those with enough members) first.
``transfer_prior(xs, costs, successes, ...) -> TransferPrior``
    the best cluster's weighted mean as ``Prior(mean, sigma, points)``: ``sigma`` is the
    weighted spread of the cluster around the mean (clipped to ``sigma_bounds``); ``points`` are
    the mean and the cluster's best trial, to be injected.
``map_point(x, source, target) -> np.ndarray``
    a normalised point of one ``ParameterSpace`` in another (through the skill's parameters;
    parameters the source lacks take the target's defaults), for priors across domains.
``ProblemSignature(skill, scene, parameters=(), taxonomy=None)`` and ``.from_problem(problem, space)``
``problem_distance(a, b) -> float`` / ``similarity(a, b) -> float`` / ``most_similar(target, candidates)``
    which earlier experiment to take the prior from: only the same skill is comparable
    (distance ``inf`` otherwise); then the RMS of the relative scene-parameter differences
    (a missing parameter counts 1), plus the share of learned parameters not in common, plus 1
    for a different taxonomy class.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from sklearn.cluster import AgglomerativeClustering

from mios.errors import LearningError, ValidationError
from services.learning.optimizers.base import Prior
from services.learning.space import ParameterSpace

if TYPE_CHECKING:
    from services.learning.problem import LearningProblem


def log_weights(n: int) -> np.ndarray:
    """Logarithmically decreasing, normalised weights of eq. 4.4 (largest for rank 1)."""
    if n < 1:
        raise ValidationError("n", "must be >= 1")
    raw = math.log(n + 0.5) - np.log(np.arange(1, n + 1))
    return np.asarray(raw / raw.sum())


def weighted_mean(xs: Sequence[Any] | np.ndarray, costs: Sequence[float] | np.ndarray) -> np.ndarray:
    """theta* of eq. 4.3: points ranked by ascending cost, weighted by :func:`log_weights`."""
    X = np.asarray(xs, dtype=float)
    c = np.asarray(costs, dtype=float).reshape(-1)
    if X.ndim != 2 or X.shape[0] != c.size or c.size == 0:
        raise ValidationError("xs", "need one point per cost and at least one point")
    order = np.argsort(c, kind="stable")
    return np.asarray(log_weights(c.size) @ X[order])


def _arrays(xs: Any, costs: Any, successes: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    X = np.asarray(xs, dtype=float)
    c = np.asarray(costs, dtype=float).reshape(-1)
    s = np.asarray(successes, dtype=bool).reshape(-1)
    if X.ndim != 2 or not (X.shape[0] == c.size == s.size):
        raise ValidationError("xs", "need (trials, dim) points with one cost and one success flag each")
    if not np.all(np.isfinite(X)) or not np.all(np.isfinite(c)):
        raise ValidationError("xs", "points and costs must be finite")
    return X, c, s


def cluster_successes(
    xs: Any, costs: Any, successes: Any, distance_threshold: float = 0.25, min_cluster: int = 3
) -> list[np.ndarray]:
    """Clusters of successful trials (indices into ``xs``), the best performing first.

    Clusters with at least ``min(min_cluster, n_successes)`` members rank by mean cost before
    smaller ones, so one lucky trial does not outweigh a robust region.
    """
    X, c, s = _arrays(xs, costs, successes)
    idx = np.flatnonzero(s)
    if idx.size == 0:
        return []
    if idx.size == 1:
        return [idx]
    labels = AgglomerativeClustering(
        n_clusters=None, distance_threshold=distance_threshold, linkage="average"
    ).fit_predict(X[idx])
    groups = [idx[labels == k] for k in np.unique(labels)]
    need = min(min_cluster, idx.size)
    groups.sort(key=lambda g: (len(g) < need, float(c[g].mean()), int(g[0])))
    return groups


@dataclass(frozen=True)
class TransferPrior:
    """A prior from an earlier experiment, with what it was computed from."""

    prior: Prior
    cluster_size: int
    n_successes: int
    cluster_cost: float


def transfer_prior(
    xs: Any,
    costs: Any,
    successes: Any,
    distance_threshold: float = 0.25,
    min_cluster: int = 3,
    sigma_bounds: tuple[float, float] = (0.02, 0.3),
) -> TransferPrior:
    """The best cluster's log-weighted mean (eq. 4.3/4.4) as a prior for the next experiment."""
    X, c, _ = _arrays(xs, costs, successes)
    groups = cluster_successes(xs, costs, successes, distance_threshold, min_cluster)
    if not groups:
        raise LearningError("no successful trial to derive a prior from")
    best = groups[0]
    order = best[np.argsort(c[best], kind="stable")]
    w = log_weights(order.size)
    mean = np.clip(w @ X[order], 0.0, 1.0)
    lo, hi = sigma_bounds
    if order.size > 1:
        spread = float(np.sqrt(np.sum(w * np.sum((X[order] - mean) ** 2, axis=1)) / X.shape[1]))
        sigma = float(np.clip(spread, lo, hi))
    else:
        sigma = float(np.clip(0.1, lo, hi))
    points = (tuple(float(v) for v in mean), tuple(float(v) for v in X[order[0]]))
    return TransferPrior(
        prior=Prior(mean=points[0], sigma=sigma, points=points),
        cluster_size=int(order.size),
        n_successes=int(sum(len(g) for g in groups)),
        cluster_cost=float(c[best].mean()),
    )


def map_point(x: Any, source: ParameterSpace, target: ParameterSpace) -> np.ndarray:
    """A normalised point of ``source`` expressed in ``target`` (clipped into its domain)."""
    return target.to_unit(source.to_params(x), fill_defaults=True)


# ---- similarity between problems ---------------------------------------------------------------
@dataclass(frozen=True)
class ProblemSignature:
    """What makes two learning problems comparable."""

    skill: str
    scene: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    parameters: tuple[str, ...] = ()
    taxonomy: str | None = None

    @classmethod
    def from_problem(cls, problem: LearningProblem, space: ParameterSpace | None = None) -> ProblemSignature:
        return cls(
            skill=problem.skill,
            scene=MappingProxyType(dict(problem.scene)),
            parameters=space.names if space is not None else tuple(problem.domain),
            taxonomy=problem.taxonomy,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "skill": self.skill,
            "scene": dict(self.scene),
            "parameters": list(self.parameters),
            "taxonomy": self.taxonomy,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ProblemSignature:
        return cls(
            str(d["skill"]),
            MappingProxyType(dict(d.get("scene", {}))),
            tuple(d.get("parameters", ())),
            d.get("taxonomy"),
        )


def _relative_difference(a: Any, b: Any) -> float:
    try:
        va = np.asarray(a, dtype=float).reshape(-1)
        vb = np.asarray(b, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return 0.0 if a == b else 1.0
    if va.shape != vb.shape:
        return 1.0
    scale = np.maximum(np.maximum(np.abs(va), np.abs(vb)), 1e-12)
    return float(np.sqrt(np.mean((np.abs(va - vb) / scale) ** 2)))


def problem_distance(a: ProblemSignature, b: ProblemSignature) -> float:
    """0 for identical problems; ``inf`` for different skills (their parameters do not compare)."""
    if a.skill != b.skill:
        return float("inf")
    keys = sorted(set(a.scene) | set(b.scene))
    diffs = [
        _relative_difference(a.scene[k], b.scene[k]) if k in a.scene and k in b.scene else 1.0 for k in keys
    ]
    d = float(np.sqrt(np.mean(np.square(diffs)))) if diffs else 0.0
    pa, pb = set(a.parameters), set(b.parameters)
    if pa or pb:
        d += 1.0 - len(pa & pb) / len(pa | pb)
    if a.taxonomy != b.taxonomy:
        d += 1.0
    return d


def similarity(a: ProblemSignature, b: ProblemSignature) -> float:
    """``1 / (1 + distance)``: 1 for identical problems, 0 for different skills."""
    return 1.0 / (1.0 + problem_distance(a, b))


def most_similar(target: ProblemSignature, candidates: Sequence[ProblemSignature]) -> int | None:
    """Index of the closest comparable candidate (the earliest on ties), ``None`` if none compares."""
    best, best_d = None, float("inf")
    for i, cand in enumerate(candidates):
        d = problem_distance(target, cand)
        if d < best_d:
            best, best_d = i, d
    return best
