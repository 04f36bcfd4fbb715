"""The A* planner against exhaustive search, its heuristics against their definitions and the
true cost-to-go, and the thesis's example (table 4.8)."""

from __future__ import annotations

import math
import random
from collections.abc import Callable
from functools import cache
from pathlib import Path

import pytest

from mios.planning import PlanImpossible, compile_graph, parse_problem, plan
from mios.planning.generators import binary, random_problem, strongly_connected
from mios.planning.heuristics import CriticalPath, make_heuristic
from mios.planning.problem import load_problem
from mios.planning.search import Search
from tests.planning_oracle import exhaustive_cost

PLANS = Path(__file__).resolve().parent.parent / "config" / "plans"


def instances(n: int, seed: int = 0) -> list[dict]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        out.append(random_problem(rng, n_parts=rng.choice([3, 4, 4, 5]), n_agents=rng.choice([1, 2, 2, 3])))
    return out


def check_plan(d: dict, result) -> None:
    """The plan is valid under INTERFACES.md's semantics and its cost is what it claims."""
    present = {p: None for p in d["parts"]}
    reach = d.get("reach", {})
    total = 0.0
    for step in result.steps:
        agents = [a.agent for a in step.assignments]
        assert len(agents) == len(set(agents)), "an agent twice in one step"
        used: list[str] = []
        costs = []
        for a in step.assignments:
            act = next(x for x in d["actions"] if x["name"] == a.action)
            assert all(i in present for i in act["inputs"]), f"{a.action}: inputs not present"
            used += act["inputs"]
            c = d["cost"][a.agent][a.action]
            assert c is not None
            need = any(
                (i in d["parts"] and a.agent in reach and i not in reach[a.agent])
                or (i not in d["parts"] and present[i] != a.agent)
                for i in act["inputs"]
            )
            if d.get("hand_over", 0.0) > 0:  # a free hand-over is not tracked (nor reported)
                assert need == a.hand_over
            costs.append(c + (d.get("hand_over", 0.0) if need else 0.0))
        assert len(used) == len(set(used)), "inputs shared within a step"
        for a in step.assignments:
            act = next(x for x in d["actions"] if x["name"] == a.action)
            for i in act["inputs"]:
                del present[i]
            present[act["output"]] = a.agent
        total += max(costs)
    assert d["goal"] in present
    assert total == pytest.approx(result.cost)


def _cost_to_go(s: Search, goal: int) -> Callable[[int, int], float]:
    """The exact cost-to-go of a search state (code, mask): exhaustive, memoised."""
    goal_bit = 1 << goal

    @cache
    def to_go(code: int, mask: int) -> float:
        if mask & goal_bit:
            return 0.0
        return min((c + to_go(c2, m2) for c, c2, m2, _ in s.successors(code, mask)), default=math.inf)

    return to_go


def test_planner_cost_equals_exhaustive_search_on_random_instances() -> None:
    n_possible = n_handover = n_impossible = n_far = 0
    for k, d in enumerate(instances(160)):
        want = exhaustive_cost(d)
        problem = parse_problem(d)
        for h in ("critical_path", "critical_path_basic", "thesis", "zero"):
            if math.isinf(want):
                with pytest.raises(PlanImpossible):
                    plan(problem, h)
                continue
            got = plan(problem, h)
            assert got.cost == pytest.approx(want), f"instance {k}, heuristic {h}"
            check_plan(d, got)
        if math.isinf(want):
            n_impossible += 1
        else:
            n_possible += 1
            n_handover += any(a.hand_over for s in plan(problem).steps for a in s.assignments)
            n_far += bool(d.get("reach")) and d.get("hand_over", 0) > 0
    # the sample covers what it should: plans with hand-overs, limited reach, impossible goals
    assert n_possible >= 100 and n_handover >= 30 and n_impossible >= 5 and n_far >= 30


def test_synthetic_families_match_exhaustive_search() -> None:
    for seed in range(4):
        for d in (strongly_connected(4, seed=seed), strongly_connected(4, 3, seed=seed, hand_over=2.0),
                  binary(2, seed=seed), binary(2, 3, seed=seed, hand_over=3.0)):  # fmt: skip
            assert plan(parse_problem(d)).cost == pytest.approx(exhaustive_cost(d))


def test_heuristic_is_admissible_and_consistent_against_the_true_cost_to_go() -> None:
    """Every state reachable on small instances: random ones (one to three agents, hand-overs,
    limited reach, unreachable parts) and two-agent binary and strongly connected ones, where
    the pairing bound is at work. The default bound is never below the basic one."""
    checked = tighter = 0
    two_agents = [binary(3, seed=s) for s in range(3)] + [binary(3, seed=s, hand_over=4.0) for s in range(2)]
    two_agents += [strongly_connected(4, seed=s, hand_over=h) for s, h in ((0, 0.0), (1, 3.0))]
    for d in instances(60, seed=7) + two_agents:
        try:
            g = compile_graph(parse_problem(d))
        except PlanImpossible:
            continue
        s = Search(g)
        to_go = _cost_to_go(s, g.goal)

        basic = make_heuristic(g, "critical_path_basic", s.bits, s.track)
        for kind in ("critical_path", "critical_path_basic", "thesis"):
            h = make_heuristic(g, kind, s.bits, s.track)
            seen = {(s.start_code, s.start_mask)}
            todo = [(s.start_code, s.start_mask)]
            while todo:
                code, mask = todo.pop()
                hv = h(code, mask)
                assert hv <= to_go(code, mask) + 1e-9, "not admissible"
                if kind == "critical_path":
                    hb = basic(code, mask)
                    assert hv >= hb - 1e-9, "looser than the basic bound"
                    tighter += hv > hb + 1e-9
                for c, c2, m2, _ in s.successors(code, mask):
                    assert hv <= c + h(c2, m2) + 1e-9, "not consistent"
                    if (c2, m2) not in seen:
                        seen.add((c2, m2))
                        todo.append((c2, m2))
                checked += 1
    assert checked > 500 and tighter > 20


def test_compiled_bound_equals_its_python_definition() -> None:
    for d in [*instances(40, seed=3), strongly_connected(5, 3, seed=1, hand_over=4.0), binary(3, seed=2)]:
        try:
            g = compile_graph(parse_problem(d))
        except PlanImpossible:
            continue
        s = Search(g)
        h = CriticalPath(g, s.bits, s.track)
        frontier = [(s.start_code, s.start_mask)]
        for _ in range(3):
            frontier = [(c2, m2) for code, mask in frontier for _, c2, m2, _ in s.successors(code, mask)][
                :200
            ]
            for code, mask in frontier:
                if mask >> g.goal & 1:
                    continue
                assert h(code, mask) == pytest.approx(h.python(*h.decode(code, mask)))


def test_thesis_example_c2_keeps_the_human_to_what_the_robots_cannot_do() -> None:
    c1 = load_problem(PLANS / "thesis_c1.json")
    c2 = load_problem(PLANS / "thesis_c2.json")
    p1, p2 = plan(c1), plan(c2)
    human2 = [a for s in p2.steps for a in s.assignments if a.agent == "h"]
    assert len(human2) == 1
    assert all(c2.cost[r][human2[0].action] is None for r in ("r1", "r2"))
    # C1 (time only) uses the human also where a robot could act, and finishes sooner
    human1 = [a for s in p1.steps for a in s.assignments if a.agent == "h"]
    assert any(c1.cost["r1"][a.action] is not None or c1.cost["r2"][a.action] is not None for a in human1)
    assert p1.cost < sum(s.cost for s in p2.steps)
    # the human reaches no atomic part: its assignments on atomic inputs are hand-overs
    for a in human1 + human2:
        assert a.hand_over
    for f, result in (("thesis_c1.json", p1), ("thesis_c2.json", p2)):
        import json

        d = json.loads((PLANS / f).read_text())
        assert result.cost == pytest.approx(exhaustive_cost(d))
        check_plan(d, result)
        assert result.h0 <= result.cost


def test_impossible_plans_are_reported_with_the_reason() -> None:
    base = {
        "parts": ["p1", "p2", "p3"],
        "actions": [{"name": "a1", "inputs": ["p1", "p2"], "output": "s12"},
                    {"name": "a2", "inputs": ["s12", "p3"], "output": "s123"}],
        "goal": "s123",
        "agents": ["r1", "h"],
        "cost": {"r1": {"a1": 1, "a2": None}, "h": {"a1": 2, "a2": None}},
    }  # fmt: skip
    with pytest.raises(PlanImpossible) as exc:
        plan(parse_problem(base))
    assert "a2" in str(exc.value) and "no agent can do" in str(exc.value)
    far = {
        **base,
        "cost": {"r1": {"a1": 1, "a2": 1}, "h": {"a1": 2, "a2": 2}},
        "reach": {"r1": ["p1", "p2"], "h": []},
    }
    with pytest.raises(PlanImpossible) as exc:
        plan(parse_problem(far))
    assert "p3" in str(exc.value) and "reach" in str(exc.value)
    # the same with p3 in r1's reach is possible, and h never touches it without a hand-over
    ok = {**far, "reach": {"r1": ["p1", "p2", "p3"], "h": []}}
    assert plan(parse_problem(ok)).cost == pytest.approx(exhaustive_cost(ok))


def test_larger_synthetic_instances_are_solved_optimally_by_every_heuristic() -> None:
    """The critical-path heuristic against uniform-cost search on instances too big for the oracle."""
    for d in (
        strongly_connected(6, seed=5),
        binary(3, seed=4),
        strongly_connected(5, 3, seed=2, hand_over=3.0),
    ):
        p = parse_problem(d)
        a, z = plan(p, "critical_path"), plan(p, "zero")
        assert a.cost == pytest.approx(z.cost)
        assert a.expanded <= z.expanded


def test_compiled_search_is_the_python_search() -> None:
    """The numba search and the Python search expand the same states and find the same cost."""
    n = 0
    for d in [
        *instances(60, seed=11),
        binary(3, seed=1),
        binary(4, seed=3),
        binary(4, seed=1, hand_over=3.0),  # two agents, builders tracked: the warm-started pairing
        binary(2, 3, seed=2, hand_over=2.0),
    ]:
        try:
            s = Search(compile_graph(parse_problem(d)))
        except PlanImpossible:
            continue
        if not s.packed:
            continue
        for h in ("critical_path", "critical_path_basic", "zero"):
            a, b = s.run(h, engine="compiled"), s.run(h, engine="python")
            assert a.cost == pytest.approx(b.cost)
            assert (a.expanded, a.generated) == (b.expanded, b.generated)
            check_plan(d, a)
        n += 1
    assert n >= 40


def test_unknown_heuristic_or_engine_is_a_validation_error_naming_the_choices() -> None:
    from mios.errors import ValidationError

    p = parse_problem(binary(2, seed=0))
    with pytest.raises(ValidationError) as exc:
        plan(p, "astar")
    assert exc.value.field == "heuristic" and "critical_path" in exc.value.data["valid"]
    with pytest.raises(ValidationError) as exc:
        plan(p, engine="gpu")
    assert exc.value.field == "engine"
    with pytest.raises(ValidationError):
        plan(p, "thesis", engine="compiled")  # the compiled search has no thesis heuristic


def test_part_owner_table_finds_every_part_up_to_bit_62() -> None:
    """The kernel's owner table (a de Bruijn lookup per set bit) against a plain bit loop."""
    import numpy as np

    from mios.planning.kernels import _owners_into

    rng = random.Random(5)
    for _ in range(200):
        free = list(range(63))
        rng.shuffle(free)
        masks = []
        while free and len(masks) < 8:
            k = rng.randint(1, 10)
            masks.append(sum(1 << b for b in free[:k]))
            free = free[k:]
        owner = _owners_into(np.array(masks, dtype=np.int64), np.full(64, -7, dtype=np.int64))
        want = [0] * 64
        for m in masks:
            for b in range(63):
                if m >> b & 1:
                    want[b] = m
        assert owner.tolist() == want


def test_last_step_bound_is_admissible_consistent_and_tighter_than_the_plain_pairing() -> None:
    """The pairing bound's last-step term (heuristics.py, 4b) on every reachable state of small
    two-agent instances (random AND/OR graphs with hand-overs and limited reach; binary ones,
    with and without hand-overs): never above the true cost-to-go, consistent along every step, the
    compiled kernel equal to its Python definition, never below the plain pairing bound and
    above it on some states; the one-last-step stage between the two, and below the whole
    bound (two last steps) on some states."""
    rng = random.Random(21)
    cases = [
        random_problem(rng, n_parts=rng.choice([4, 5, 5]), n_agents=2, p_alt=rng.choice([0.0, 0.2, 0.5]))
        for _ in range(70)
    ]
    cases += [binary(3, seed=s, hand_over=h) for s, h in ((5, 0.0), (6, 2.0), (7, 0.0))]
    cases += [binary(4, seed=s) for s in range(4)] + [binary(3, seed=8, hand_over=1.0, hi=5)]
    checked = tighter = deeper = with_hand_over = with_reach = 0
    for d in cases:
        try:
            g = compile_graph(parse_problem(d))
        except PlanImpossible:
            continue
        s = Search(g)
        full = CriticalPath(g, s.bits, s.track)
        if full.m_root < 0 or (full.m_child[full.m_root] < 0).all():
            continue
        plain = CriticalPath(g, s.bits, s.track, compiled=False)
        plain.m_root = -1  # the pairing bound without the last-step term
        with_hand_over += g.hand_over > 0
        with_reach += bool(d.get("reach"))
        to_go = _cost_to_go(s, g.goal)

        seen = {(s.start_code, s.start_mask)}
        todo = [(s.start_code, s.start_mask)]
        while todo:
            code, mask = todo.pop()
            hv = full(code, mask)
            assert hv <= to_go(code, mask) + 1e-9, "not admissible"
            if not mask & (1 << g.goal):
                assert hv == pytest.approx(full.python(*full.decode(code, mask)))
                hp = plain.python(*plain.decode(code, mask))
                h1 = full.middle(code, mask)  # one last step: between the two
                assert h1 == pytest.approx(full.python(*full.decode(code, mask), 1))
                assert hp - 1e-9 <= h1 <= hv + 1e-9, "the stages are not ordered"
                tighter += hv > hp + 1e-9
                deeper += hv > h1 + 1e-9
            for c, c2, m2, _ in s.successors(code, mask):
                assert hv <= c + full(c2, m2) + 1e-9, "not consistent"
                if (c2, m2) not in seen:
                    seen.add((c2, m2))
                    todo.append((c2, m2))
            checked += 1
    assert checked > 2000 and tighter > 300 and deeper > 50 and with_hand_over >= 5 and with_reach >= 5


def test_compiled_search_outgrows_its_initial_tables_like_the_python_search() -> None:
    """The packed search starts with a 256-row step buffer and 1 024 slots / a 4 096-row heap and
    grows them in its outer loop (an expansion that does not fit is redone): five agents give the
    start state 500 steps, and the weaker basic bound over a 16-part assembly with hand-overs
    visits ~10⁵ successors. Same cost, states and plan checks as the Python search."""
    cases = [
        (binary(3, agents=5, seed=1, hand_over=2.0), ("critical_path", "zero")),
        (binary(4, seed=5, hand_over=3.0), ("critical_path_basic",)),
    ]
    for d, heuristics in cases:
        s = Search(compile_graph(parse_problem(d)))
        assert s.packed
        for h in heuristics:
            a, b = s.run(h, engine="compiled"), s.run(h, engine="python")
            assert a.cost == pytest.approx(b.cost)
            assert (a.expanded, a.generated) == (b.expanded, b.generated)
            check_plan(d, a)
    assert s.run("critical_path_basic", engine="compiled").generated > 50_000
    five = Search(compile_graph(parse_problem(cases[0][0])))
    assert len(five.successors(five.start_code, five.start_mask)) > 256
