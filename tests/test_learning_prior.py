"""Transfer maths: eq. 4.3/4.4 weights, clustering, priors that cut learning effort, similarity."""

from __future__ import annotations

import math
from types import MappingProxyType

import numpy as np
import pytest

from mios.errors import LearningError
from services.learning.metrics import learning_effort, learning_effort_ratio
from services.learning.optimizers import make_optimizer
from services.learning.prior import (
    ProblemSignature,
    cluster_successes,
    log_weights,
    map_point,
    most_similar,
    problem_distance,
    similarity,
    transfer_prior,
    weighted_mean,
)
from services.learning.problem import parse_problem
from services.learning.space import ParameterSpace


def test_log_weights_follow_eq_4_4() -> None:
    raw = [math.log(3.5) - math.log(i) for i in (1, 2, 3)]
    assert log_weights(3) == pytest.approx([r / sum(raw) for r in raw])
    assert log_weights(3) == pytest.approx([0.63704, 0.28457, 0.07839], abs=1e-5)
    assert log_weights(1).tolist() == [1.0]
    w = log_weights(10)
    assert w.sum() == pytest.approx(1.0) and np.all(np.diff(w) < 0)


def test_weighted_mean_ranks_points_by_cost() -> None:
    xs = [[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]]
    costs = [3.0, 1.0, 2.0]  # ranks: [0, 1] first, [0, 0] second, [1, 0] third
    w = log_weights(3)
    assert weighted_mean(xs, costs) == pytest.approx([w[2], w[0]])


def _two_regions(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    good = 0.2 + 0.03 * rng.standard_normal((8, 3))  # consistently cheap
    bad = 0.8 + 0.03 * rng.standard_normal((8, 3))  # more expensive
    lucky = np.array([[0.5, 0.9, 0.1]])  # one very cheap outlier
    fails = rng.random((6, 3))
    xs = np.vstack([good, bad, lucky, fails])
    costs = np.concatenate([1.0 + 0.1 * rng.random(8), 2.0 + 0.1 * rng.random(8), [0.5], 6.0 + rng.random(6)])
    ok = np.array([True] * 17 + [False] * 6)
    return xs, costs, ok


def test_the_best_robust_cluster_wins_over_a_lucky_single_trial() -> None:
    xs, costs, ok = _two_regions(np.random.default_rng(0))
    groups = cluster_successes(xs, costs, ok)
    assert sorted(groups[0].tolist()) == list(range(8))
    tp = transfer_prior(xs, costs, ok)
    assert tp.cluster_size == 8 and tp.n_successes == 17
    mean = np.array(tp.prior.mean)
    order = np.argsort(costs[:8])
    assert mean == pytest.approx(log_weights(8) @ xs[:8][order])
    assert np.allclose(mean, 0.2, atol=0.05)
    assert tp.prior.sigma is not None and 0.02 <= tp.prior.sigma <= 0.06
    assert tp.prior.points[0] == tp.prior.mean and tp.prior.points[1] == tuple(xs[int(order[0])])


def test_no_success_no_prior() -> None:
    with pytest.raises(LearningError, match="no successful trial"):
        transfer_prior([[0.1, 0.2]], [5.0], [False])


def _shifted_sphere(centre: np.ndarray):  # type: ignore[no-untyped-def]
    def f(x: np.ndarray) -> float:
        return 0.2 + float(np.sum((x - centre) ** 2)) * 10.0

    return f


def _learn(f, seed: int, prior=None) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    opt = make_optimizer("cmaes", 6, seed, prior=prior, population=10)
    while opt.n_told < 130:
        xs = opt.ask(10)
        opt.tell(xs, [f(x) for x in xs], [True] * len(xs))
    h = opt.history
    return np.array([o.x for o in h]), np.array([o.cost for o in h])


def test_a_transferred_prior_cuts_the_learning_effort_of_a_similar_task() -> None:
    """Level-1-like transfer: learn task A, start task B (optimum moved a little) from A's prior."""
    a = _shifted_sphere(np.array([0.7, 0.2, 0.6, 0.3, 0.8, 0.4]))
    b = _shifted_sphere(np.array([0.72, 0.23, 0.58, 0.3, 0.77, 0.42]))
    xs, costs = _learn(a, seed=100)
    prior = transfer_prior(xs, costs, np.ones(len(costs), dtype=bool)).prior
    cold = [_learn(b, seed)[1] for seed in range(5)]
    warm = [_learn(b, seed, prior)[1] for seed in range(5)]
    le_cold = np.median([learning_effort(c) for c in cold])
    le_warm = np.median([learning_effort(w) for w in warm])
    assert le_warm < 0.7 * le_cold, (le_warm, le_cold)  # >= 30 % less effort (median of 5 seeds)
    assert np.median([learning_effort_ratio(c, w) for c, w in zip(cold, warm, strict=True)]) < 0.5


def test_map_point_moves_a_prior_between_domains() -> None:
    skill = {"f": {"default": 1.0, "min": 0.0, "max": 10.0}, "g": {"default": 0.5, "min": 0.0, "max": 1.0}}
    src = ParameterSpace.from_skill(skill, {"f": [0.0, 10.0]})
    dst = ParameterSpace.from_skill(skill, {"f": [2.0, 6.0], "g": [0.0, 1.0]})
    assert map_point([0.5], src, dst) == pytest.approx([0.75, 0.5])  # f = 5; g takes its default
    assert map_point([1.0], src, dst) == pytest.approx([1.0, 0.5])  # f = 10 clipped to 6


def test_most_similar_prefers_the_same_skill_and_the_closest_scene() -> None:
    target = ProblemSignature("insertion", MappingProxyType({"peg_radius": 0.006, "clearance": 0.0005}))
    cands = [
        ProblemSignature("press", MappingProxyType({"peg_radius": 0.006, "clearance": 0.0005})),
        ProblemSignature("insertion", MappingProxyType({"peg_radius": 0.010, "clearance": 0.0005})),
        ProblemSignature("insertion", MappingProxyType({"peg_radius": 0.005, "clearance": 0.0005})),
        ProblemSignature("insertion", MappingProxyType({"peg_radius": 0.006})),
    ]
    assert problem_distance(target, cands[0]) == math.inf and similarity(target, cands[0]) == 0.0
    assert most_similar(target, cands) == 2
    assert similarity(target, target) == 1.0
    assert most_similar(target, cands[:1]) is None
    assert problem_distance(target, ProblemSignature.from_dict(target.to_dict())) == 0.0


def test_signature_from_a_problem() -> None:
    p = parse_problem(
        '[problem]\nname="n"\nskill="insertion"\nobjects={}\ntrials=3\nt_max=1.0\ntaxonomy="insertion/key"\n'
        "[problem.scene]\nclearance=0.001\n[problem.domain]\nf=[0.0,1.0]\n"
    )
    sig = ProblemSignature.from_problem(p)
    assert sig.skill == "insertion" and sig.parameters == ("f",) and sig.taxonomy == "insertion/key"
    other = ProblemSignature(
        "insertion", MappingProxyType({"clearance": 0.001}), ("f",), "insertion/cylinder"
    )
    assert problem_distance(sig, other) == pytest.approx(1.0)  # only the taxonomy class differs
