"""The validation stage's maths and choices without daemons: the Wilson interval against its
definition, the recommendation rule (never worse than the defaults), candidate selection (the
optimiser's answer first, then distinct points ranked by smoothed cost), the plan's seeds, the
physics/robot verdicts and the new problem-file keys."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from mios.errors import LearningError, ValidationError
from services.learning.engine import trial_seed
from services.learning.experiment import episode_success, summarize
from services.learning.optimizers import make_optimizer
from services.learning.problem import cost_from_result, judged_success, parse_problem, verdicts
from services.learning.space import ParameterSpace
from services.learning.validation import (
    Candidate,
    choose,
    race,
    run_stats,
    rungs,
    select_candidates,
    shrink_candidates,
    validation_plan,
    wilson,
)

BASE = """
[problem]
name = "p"
skill = "insertion"
objects = { Container = "hole", Approach = "hole_approach" }
trials = 10
t_max = 5.0
"""


def test_wilson_matches_its_definition() -> None:
    # the interval is where |p_hat - p| / sqrt(p (1 - p) / n) = z: solve the quadratic numerically
    z = float(norm.ppf(0.975))
    for k, n in [(20, 20), (0, 20), (10, 20), (2, 20), (1, 3), (29, 130)]:
        lo, hi = wilson(k, n)
        ph = k / n
        for p in (lo, hi):
            if 0 < p < 1:
                assert abs(ph - p) / math.sqrt(p * (1 - p) / n) == pytest.approx(z, rel=1e-9)
    assert wilson(20, 20)[0] == pytest.approx(0.8389, abs=1e-4) and wilson(20, 20)[1] == 1.0
    assert wilson(0, 20) == (0.0, pytest.approx(0.1611, abs=1e-4))
    assert wilson(0, 0) == (0.0, 1.0)
    with pytest.raises(ValidationError, match="successes"):
        wilson(3, 2)


@given(st.integers(0, 200), st.integers(1, 200))
def test_wilson_interval_holds_the_estimate(k: int, n: int) -> None:
    k = min(k, n)
    lo, hi = wilson(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    if k < n:  # one more success never lowers the bound
        assert wilson(k + 1, n)[0] >= lo


def _runs(successes: int, n: int, time_s: float, t_max: float = 5.0) -> list[dict[str, Any]]:
    return [
        {
            "success": i < successes,
            "duration": time_s if i < successes else t_max,
            "cost": time_s if i < successes else t_max + 0.01,
        }
        for i in range(n)
    ]


def test_run_stats_fields() -> None:
    s = run_stats(_runs(18, 20, 2.0))
    assert s["n"] == 20 and s["successes"] == 18 and s["success_rate"] == 0.9
    assert s["ci95"] == [round(wilson(18, 20)[0], 4), round(wilson(18, 20)[1], 4)]
    assert s["mean_time"] == 2.0  # over the successful runs
    assert s["mean_cost"] == pytest.approx((18 * 2.0 + 2 * 5.01) / 20)
    empty = run_stats(_runs(0, 5, 1.0))
    assert empty["mean_time"] is None and empty["success_rate"] == 0.0


def test_choose_prefers_validated_success_then_cost_and_keeps_the_defaults_otherwise() -> None:
    defaults = run_stats(_runs(20, 20, 2.7))
    lucky = run_stats(_runs(2, 20, 1.6))  # the issue's case: fast once, fails on fresh seeds
    faster = run_stats(_runs(20, 20, 2.1))
    almost = run_stats(_runs(19, 20, 1.5))
    assert choose([defaults, lucky], 0) == 0
    assert choose([defaults, lucky, faster], 0) == 2
    assert choose([defaults, almost], 0) == 0  # faster but less reliable: not recommended
    assert choose([defaults, run_stats(_runs(20, 20, 2.7))], 0) == 0  # a tie keeps the defaults
    weak = run_stats(_runs(10, 20, 3.0))
    assert choose([weak, run_stats(_runs(15, 20, 3.5))], 0) == 1  # defaults can be beaten on success


@settings(max_examples=60)
@given(st.lists(st.tuples(st.integers(0, 10), st.floats(0.5, 5.0)), min_size=1, max_size=5))
def test_the_recommendation_never_validates_worse_than_the_defaults(cands: list[tuple[int, float]]) -> None:
    stats = [run_stats(_runs(k, 10, t)) for k, t in cands]
    i = choose(stats, 0)
    lo = [s["ci95"][0] for s in stats]
    assert lo[i] >= lo[0]
    if i != 0:
        assert lo[i] > lo[0] or stats[i]["mean_cost"] < stats[0]["mean_cost"]


def _space() -> ParameterSpace:
    return ParameterSpace.from_skill(
        {
            "a": {"default": 0.5, "min": 0.0, "max": 1.0, "learnable": True},
            "b": {"default": 0.5, "min": 0.0, "max": 1.0, "learnable": True},
        }
    )


def test_candidates_rank_by_smoothed_cost_not_by_the_luckiest_trial() -> None:
    space = _space()
    rng = np.random.default_rng(0)
    trials = []
    # a region around (0.2, 0.2) that is reliably fairly fast; one lucky trial at (0.9, 0.9) whose
    # neighbours all fail
    for i in range(12):
        x = np.clip(np.array([0.2, 0.2]) + 0.03 * rng.standard_normal(2), 0, 1)
        trials.append(
            {"id": i, "x": x.tolist(), "parameters": space.to_params(x), "cost": 2.0, "success": True}
        )
    trials.append({"id": 12, "x": [0.9, 0.9], "parameters": space.to_params([0.9, 0.9]), "cost": 1.0,
                   "success": True})  # fmt: skip
    for i, d in enumerate([(0.88, 0.9), (0.92, 0.9), (0.9, 0.87), (0.9, 0.93)]):
        trials.append(
            {"id": 13 + i, "x": list(d), "parameters": space.to_params(d), "cost": 5.0, "success": False}
        )
    cands = select_candidates(trials, space, None, 3)
    assert len(cands) == 3 and all(c.source == "search" for c in cands)
    assert cands[0].x is not None and max(cands[0].x) < 0.4, "the reliable region ranks first"
    assert "trial 12" not in [c.label for c in cands[:2]]
    xs = [np.asarray(c.x) for c in cands]
    assert all(np.max(np.abs(a - b)) >= 0.02 for i, a in enumerate(xs) for b in xs[i + 1 :]), "distinct"
    # an optimiser with an answer of its own puts it first
    opt = make_optimizer("cmaes", 2, 0)
    xs_ = opt.ask(opt.popsize)  # type: ignore[attr-defined]
    opt.tell(xs_, [1.0] * len(xs_), [True] * len(xs_))
    c2 = select_candidates(trials, space, opt, 2)
    assert c2[0].source == "optimizer" and c2[0].label == "cmaes answer" and c2[1].source == "search"
    assert Candidate.from_dict(c2[0].to_dict()) == c2[0]


@pytest.mark.parametrize("seed", range(4))
def test_cmaes_answer_is_where_it_samples_also_next_to_a_bound(seed: int) -> None:
    """CMA-ES's answer (the first validation candidate) on a sphere whose optimum (0.1 per
    coordinate) is near the lower bound: cma's genotype mean wanders below 0 there, and clipping
    it (what the answer used to be) landed on the bound, ~10x the cost of the sampled points'
    centre. The answer must be at least as good as a typical point of the last generation, close
    to the optimum, and the same after a restore from the stored state."""
    from services.learning.optimizers import restore_optimizer
    from services.learning.optimizers.base import Prior

    def cost(x: np.ndarray) -> float:
        return float(np.sum((np.asarray(x) - 0.1) ** 2))

    opt = make_optimizer("cmaes", 8, seed, population=13, prior=Prior(mean=tuple([0.3] * 8)))
    last: list[float] = []
    while opt.n_told < 130:
        xs = opt.ask(13)
        last = [cost(x) for x in xs]
        opt.tell(xs, last, [True] * len(xs))
    rec = opt.recommend()
    assert rec is not None and np.all((rec >= 0) & (rec <= 1))
    assert cost(rec) < float(np.median(last)), (cost(rec), last)
    assert cost(rec) < 0.02, cost(rec)  # start: 0.32; clipped genotype mean: 0.05-0.07
    again = restore_optimizer(opt.state_dict()).recommend()
    assert again is not None and np.allclose(again, rec) and np.allclose(opt.recommend(), rec)


def test_plan_gives_every_candidate_the_same_fresh_seeds_interleaved() -> None:
    cands = [Candidate("defaults", "defaults", {}), Candidate("trial 3", "search", {"a": 0.1}, (0.1, 0.5))]
    plan = validation_plan(cands, 4, seed=7)
    assert [p["candidate"] for p in plan] == [0, 1] * 4
    seeds = {c: [p["seed"] for p in plan if p["candidate"] == c] for c in (0, 1)}
    assert seeds[0] == seeds[1] and len(set(seeds[0])) == 4
    search = {trial_seed(7, i) for i in range(1000)}
    assert not search & set(seeds[0]), "validation seeds are never search-trial seeds"


def test_shrunk_candidates_lie_between_the_defaults_and_each_candidate() -> None:
    space = _space()  # defaults at (0.5, 0.5)
    far = Candidate("trial 4", "search", space.to_params([0.9, 0.1]), (0.9, 0.1))
    near = Candidate("cmaes answer", "optimizer", space.to_params([0.51, 0.5]), (0.51, 0.5))
    out = shrink_candidates([near, far], space, [0.25, 0.5, 0.75])
    # the answer next to the defaults has no shrunk points (within min_distance of the defaults)
    assert [c.label for c in out] == ["trial 4 x0.25", "trial 4 x0.5", "trial 4 x0.75"]
    for c, a in zip(out, [0.25, 0.5, 0.75], strict=True):
        assert c.source == "shrunk" and c.search == {"from": "trial 4", "alpha": a}
        assert c.x is not None and np.allclose(c.x, [0.5 + a * 0.4, 0.5 - a * 0.4])
        assert c.parameters == space.to_params(list(c.x))
        assert Candidate.from_dict(c.to_dict()) == c
    with pytest.raises(ValidationError) as exc:
        shrink_candidates([far], space, [1.0])
    assert exc.value.field == "shrink"


def test_rungs_and_plan_continue_the_same_seed_indices() -> None:
    assert rungs(20, True) == [5, 10, 20] and rungs(20, False) == [20]
    assert rungs(3, True) == [3] and rungs(6, True) == [2, 3, 6]
    cands = [
        Candidate("defaults", "defaults", {}),
        *(Candidate(f"c{i}", "search", {"a": i}) for i in range(3)),
    ]
    whole = validation_plan(cands, 6, seed=1)
    first = validation_plan(cands, 2, seed=1)
    later = validation_plan(cands, 6, seed=1, indices=[0, 2], start=2)
    assert [p["seed_index"] for p in later] == [2, 2, 3, 3, 4, 4, 5, 5]
    assert {(p["candidate"], p["seed"]) for p in first + later} <= {
        (p["candidate"], p["seed"]) for p in whole
    }


def test_race_keeps_the_defaults_and_the_better_half_of_those_that_can_still_win() -> None:
    d = run_stats(_runs(5, 5, 2.6))
    stats = [d, run_stats(_runs(5, 5, 2.0)), run_stats(_runs(4, 5, 1.5)), run_stats(_runs(5, 5, 2.2)),
             run_stats(_runs(5, 5, 2.4)), run_stats(_runs(5, 5, 2.1))]  # fmt: skip
    # 2 failed more often than the defaults: out however fast; of 1, 3, 4, 5 the faster half
    assert race(stats, range(6), 0) == [0, 1, 5]
    assert race(stats, range(6), 0, halve=False) == [0, 1, 3, 4, 5]
    assert race(stats, [0, 2, 4], 0) == [0, 4]
    # defaults that failed too: a candidate with as many failures still can win
    stats[0] = run_stats(_runs(4, 5, 2.6))
    assert 2 in race(stats, [0, 2], 0)
    assert race([d], [0], 0) == [0]
    assert race(stats, range(6), 0, halve=False) == [0, 1, 2, 3, 4, 5]


def test_choose_only_counts_candidates_that_ran_every_seed() -> None:
    defaults = run_stats(_runs(15, 20, 2.7))
    dropped = run_stats(_runs(5, 5, 1.5))  # Wilson lower bound 0.57 > 0.53, but only 5 seeds
    assert choose([defaults, dropped], 0) == 0
    assert choose([defaults, dropped, run_stats(_runs(18, 20, 2.5))], 0) == 2


def test_verdicts_physics_first_and_robot_fallback() -> None:
    problem = parse_problem(BASE)
    robot_only = {"state": "succeeded", "success": True, "cost": {"time": 2.0}, "duration": 2.0}
    assert verdicts(robot_only) == (True, None)
    assert cost_from_result(robot_only, problem) == (2.0, True)  # no physics verdict: the robot's
    slipped = {
        **robot_only,
        "context": {"physics": {"success": False, "peg_depth": 0.003}},
        "heuristic": 0.02,
    }
    assert verdicts(slipped) == (True, False)
    cost, ok = cost_from_result(slipped, problem)
    assert not ok and cost == pytest.approx(5.0 + 0.02)  # judged by the physics: a failure
    robot = parse_problem(BASE.replace("t_max = 5.0", 't_max = 5.0\nverdict = "robot"'))
    assert judged_success(slipped, robot) is True
    with pytest.raises(LearningError, match=r"context\.physics\.success"):
        verdicts({**robot_only, "context": {"physics": {"success": "yes"}}})
    trials = [
        {"id": 0, "status": "done", "success": False, "robot_success": True, "physics_success": False,
         "cost": 5.0, "parameters": {}},
        {"id": 1, "status": "done", "success": True, "robot_success": True, "physics_success": None,
         "cost": 2.0, "parameters": {}},
    ]  # fmt: skip
    assert summarize("k", "n", "cmaes", 0, trials, 1.0, [])["verdict_mismatch"] == 1


def test_episode_success_in_percent() -> None:
    trials = [{"status": "done", "success": i % 4 != 0} for i in range(10)]
    assert episode_success(trials, 4) == [75.0, 75.0, 50.0]


def test_problem_file_validation_repeats_verdict_learn() -> None:
    p = parse_problem(BASE)
    assert (p.validation_top_k, p.validation_seeds, p.repeats, p.verdict, p.learn) == (
        3,
        20,
        1,
        "physics",
        (),
    )
    q = parse_problem(
        BASE
        + 'repeats = 2\nverdict = "robot"\nlearn = ["dX_d"]\n[problem.validation]\ntop_k = 1\nseeds = 5\n'
    )
    assert (q.validation_top_k, q.validation_seeds, q.repeats, q.verdict, q.learn) == (
        1,
        5,
        2,
        "robot",
        ("dX_d",),
    )
    assert (p.validation_shrink, p.validation_race, q.validation_shrink) == ((0.5, 0.75), True, (0.5, 0.75))
    r = parse_problem(BASE + "[problem.validation]\nshrink = [0.25]\nrace = false\n")
    assert (r.validation_shrink, r.validation_race) == ((0.25,), False)
    assert r.to_dict()["validation"] == {"top_k": 3, "seeds": 20, "shrink": [0.25], "race": False}
    assert parse_problem({"problem": {k: v for k, v in q.to_dict().items() if k != "source"}}).to_dict() == {
        **q.to_dict(),
        "source": "<string>",
    }
    for extra, field in [
        ("repeats = 0", "problem.repeats"),
        ('verdict = "judge"', "problem.verdict"),
        ('learn = "dX_d"', "problem.learn"),
        ('learn = ["a", "a"]', "problem.learn"),
        ("[problem.validation]\nseeds = -1", "problem.validation.seeds"),
        ("[problem.validation]\ntopk = 2", "problem.validation.topk"),
        ("[problem.validation]\nshrink = [0.5, 1.0]", "problem.validation.shrink[1]"),
        ("[problem.validation]\nshrink = 0.5", "problem.validation.shrink"),
        ("[problem.validation]\nshrink = [0.5, 0.5]", "problem.validation.shrink"),
        ('[problem.validation]\nrace = "yes"', "problem.validation.race"),
    ]:
        with pytest.raises(ValidationError) as exc:
            parse_problem(BASE + extra + "\n")
        assert exc.value.field == field


def test_learn_widens_the_learnable_set() -> None:
    params = {
        "f": {"default": 3.0, "min": 0.0, "max": 20.0, "learnable": True},
        "v": {"default": [0.2, 0.5], "min": [0.001, 0.001], "max": [0.5, 1.0], "learnable": False},
        "t": {"default": 10.0, "min": 0.01, "max": 600.0, "learnable": False},
    }
    assert ParameterSpace.from_skill(params).names == ("f",)
    assert ParameterSpace.from_skill(params, learn=["v"]).names == ("f", "v")
    assert ParameterSpace.from_skill(params, {"f": [0.0, 5.0]}, learn=["v"]).names == ("f", "v")
    with pytest.raises(ValidationError) as exc:
        ParameterSpace.from_skill(params, learn=["w"])
    assert exc.value.field == "learn.w"
