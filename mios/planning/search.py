"""Team-level A* over assembly states (thesis §2.3.3.1, INTERFACES.md "Assembly planning").

A state is the set of present items and, for each built item, the agent that built it. It is held
as one integer ``code`` with ``bits`` bits per item (0 = absent, 1 = present with no builder that
matters, 2 + w = built by agent w) plus the presence bitmask ``mask``. Builders are kept only when
a hand-over can cost something (``hand_over > 0`` and more than one agent); otherwise states that
differ only in who built what are the same state.

One step assigns a non-empty set of applicable actions (inputs present, pairwise disjoint) to
distinct capable agents; it costs the maximum over its assignments of ``cost[w][a]`` plus
``hand_over`` where an input is an atomic part outside w's reach or a sub-assembly built by another
agent. A* pops the open list (a binary heap keyed by f = g + h, ties to the deeper state), keeps
a closed set, and evaluates h lazily: a successor is pushed with the lower bound max(f(parent),
g') — valid because h is consistent — and gets its real h only if it is ever popped. The first
goal state popped is optimal (see heuristics.py for why h is admissible and consistent).

States that fit one int64 (``bits × items ≤ 63``) run in ``kernels.astar_packed``, a numba twin
of this search (same states, step order, dominance rule, lazy h and tie-breaking: the tests
check that both expand the same number of states); the others run here in Python, with the
heuristic in a kernel. Pure: no I/O; ``time_s`` is the search's own ``perf_counter`` time.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np

from mios.errors import ValidationError
from mios.planning import kernels
from mios.planning.graph import INF, Graph, PlanImpossible, PlanningError, compile_graph
from mios.planning.heuristics import HEURISTICS, CriticalPath, Heuristic, make_heuristic
from mios.planning.problem import AssemblyProblem

COMPILED = ("critical_path", "critical_path_basic", "zero")  # the heuristics the packed search runs


@dataclass(frozen=True)
class Assignment:
    agent: str
    action: str
    cost: float  # this assignment's own cost, hand-over included
    hand_over: bool  # a hand-over precedes it (a part out of reach or a foreign sub-assembly)
    inputs: tuple[str, ...] = ()
    output: str = ""


@dataclass(frozen=True)
class Step:
    assignments: tuple[Assignment, ...]

    @property
    def cost(self) -> float:
        return max(a.cost for a in self.assignments)


@dataclass(frozen=True)
class Plan:
    cost: float
    steps: tuple[Step, ...]
    expanded: int  # states whose successors were generated
    generated: int  # successors generated
    time_s: float
    heuristic: str
    h0: float  # the heuristic at the start state (≤ cost)
    hand_over_s: float = 0.0  # the problem's hand-over time (part of an assignment's cost)

    def to_json(self) -> dict[str, object]:
        """INTERFACES.md's output object, plus ``schedule`` (who does what when) and search facts."""
        schedule = []
        t = 0.0
        for k, s in enumerate(self.steps):
            for a in s.assignments:
                schedule.append(
                    {
                        "step": k,
                        "agent": a.agent,
                        "action": a.action,
                        "start_s": t,
                        "duration_s": a.cost,
                        "hand_over": a.hand_over,
                    }
                )
            t += s.cost
        return {
            "cost": self.cost,
            "steps": [[{"agent": a.agent, "action": a.action} for a in s.assignments] for s in self.steps],
            "expanded": self.expanded,
            "time_s": self.time_s,
            "generated": self.generated,
            "heuristic": self.heuristic,
            "schedule": schedule,
        }


def plan(
    problem: AssemblyProblem,
    heuristic: str = "critical_path",
    max_expanded: int | None = None,
    graph: Graph | None = None,
    engine: str = "auto",
) -> Plan:
    """A cheapest plan for ``problem``; raises :class:`PlanImpossible` when there is none."""
    if heuristic not in HEURISTICS:
        raise ValidationError("heuristic", f"unknown heuristic {heuristic!r}", valid=list(HEURISTICS))
    g = graph if graph is not None else compile_graph(problem)
    return Search(g).run(heuristic, max_expanded, engine)


class Search:
    """Tables for successor generation over one compiled graph (reusable across runs)."""

    def __init__(self, g: Graph) -> None:
        self.g = g
        self.track = g.hand_over > 0 and g.n_agents > 1
        # dominance pruning is sound only where builders do not matter (see successors)
        self.prune = not self.track
        self.bits = max(1, (g.n_agents + 1).bit_length()) if self.track else 1
        b = self.bits
        field = (1 << b) - 1
        self.inmask = [sum(1 << i for i in ins) for ins in g.inputs]
        self.infield = [sum(field << (b * i) for i in ins) for ins in g.inputs]
        # actions indexed by their smallest input (one-input actions) or their two smallest inputs
        self.single: dict[int, list[int]] = {}
        self.pair: dict[int, dict[int, list[int]]] = {}
        for a, ins in enumerate(g.inputs):
            if len(ins) == 1:
                self.single.setdefault(ins[0], []).append(a)
            else:
                self.pair.setdefault(ins[0], {}).setdefault(ins[1], []).append(a)
        self.start_mask = (1 << g.n_parts) - 1
        self._cps: dict[str, CriticalPath] = {}  # per heuristic, built on first use (loads the kernel)
        self._arrays: tuple[np.ndarray, ...] = ()
        self.start_code = sum(1 << (b * i) for i in range(g.n_parts))

    def applicable(self, mask: int) -> list[int]:
        present = []
        m = mask
        while m:
            low = m & -m
            present.append(low.bit_length() - 1)
            m ^= low
        out: list[int] = []
        single, pair, inmask = self.single, self.pair, self.inmask
        for x, i in enumerate(present):
            s = single.get(i)
            if s:
                out.extend(s)
            d = pair.get(i)
            if d:
                for j in present[x + 1 :]:
                    lst = d.get(j)
                    if lst:
                        for a in lst:
                            if mask & inmask[a] == inmask[a]:
                                out.append(a)
        out.sort()  # action order, as the compiled search enumerates them
        return out

    def options(self, a: int, code: int) -> list[tuple[int, float, bool]]:
        """(agent, cost, hand-over?) for action a in the state ``code``."""
        g = self.g
        b = self.bits
        field = (1 << b) - 1
        builders = []
        if self.track:
            for i in g.inputs[a]:
                v = (code >> (b * i)) & field
                if v >= 2:
                    builders.append(v - 2)
        out = []
        ho = g.hand_over
        for w in g.capable[a]:
            need = g.static_need[w][a] or any(x != w for x in builders)
            out.append((w, g.cost[w][a] + (ho if need else 0.0), need))
        return out

    def successors(
        self, code: int, mask: int
    ) -> list[tuple[float, int, int, tuple[tuple[int, int, float, bool], ...]]]:
        """Every step from this state: (step cost, next code, next mask, assignments); where
        builders do not matter, one (the cheapest) per next state.

        Where builders do not matter, a step is left out when an idle agent could add an
        applicable action that every plan needs at no more than the step's cost: adding it is
        never worse. Proof: in any plan that continues from the smaller step, that action comes
        in some later step t; doing it now instead leaves every step in between valid (its inputs
        stay unused until t, its output is not used before t) and step t no dearer (a maximum
        over fewer assignments), while this step's maximum does not change. Repeating the
        exchange (each moves an action to an earlier step, so it ends) turns an optimal plan into
        an optimal plan of undominated steps only, which the search still generates.
        """
        g = self.g
        b = self.bits
        app = self.applicable(mask)
        opts = [self.options(a, code) for a in app]
        inmask, infield, output = self.inmask, self.infield, g.output
        track = self.track
        result: list[tuple[float, int, int, tuple[tuple[int, int, float, bool], ...]]] = []
        n = len(app)

        # free riders (builders do not matter): applicable actions that every plan needs
        riders = [k for k in range(n) if g.necessary[app[k]]] if self.prune else []

        def dominated(used_in: int, used_ag: int, cmax: float) -> bool:
            """Some idle agent could also do a needed applicable action within the step's cost."""
            for k in riders:
                if inmask[app[k]] & used_in:
                    continue
                for w, c, _ in opts[k]:
                    if c <= cmax and not used_ag >> w & 1:
                        return True
            return False

        def rec(
            start: int,
            used_in: int,
            used_field: int,
            used_ag: int,
            add_code: int,
            add_mask: int,
            cmax: float,
            chosen: tuple[tuple[int, int, float, bool], ...],
        ) -> None:
            for k in range(start, n):
                a = app[k]
                im = inmask[a]
                if im & used_in:
                    continue
                o = output[a]
                for w, c, need in opts[k]:
                    if used_ag >> w & 1:
                        continue
                    step = (*chosen, (w, a, c, need))
                    cm = c if c > cmax else cmax
                    ac = add_code | ((2 + w if track else 1) << (b * o))
                    am = add_mask | (1 << o)
                    uf = used_field | infield[a]
                    ui = used_in | im
                    ua = used_ag | (1 << w)
                    if not riders or not dominated(ui, ua, cm):
                        result.append((cm, (code & ~uf) | ac, (mask & ~ui) | am, step))
                    rec(k + 1, ui, uf, ua, ac, am, cm, step)

        rec(0, 0, 0, 0, 0, 0, 0.0, ())
        if track:
            return result
        # builders do not matter: steps that differ only in who does what lead to the same state;
        # keep the cheapest (the first of equals), in the order the states first came up
        first: dict[int, int] = {}
        kept: list[tuple[float, int, int, tuple[tuple[int, int, float, bool], ...]]] = []
        for r in result:
            x = first.get(r[1])
            if x is None:
                first[r[1]] = len(kept)
                kept.append(r)
            elif r[0] < kept[x][0]:
                kept[x] = r
        return kept

    @property
    def packed(self) -> bool:
        """The state fits one int64: the compiled search (kernels.astar_packed) can run it."""
        return self.bits * self.g.n_items <= 63 and self.g.n_items <= 63

    def run(
        self, heuristic: str = "critical_path", max_expanded: int | None = None, engine: str = "auto"
    ) -> Plan:
        """``engine``: ``compiled`` (the numba twin of this search, for states that fit an int64
        and a heuristic in ``COMPILED``), ``python``, or ``auto`` (compiled where it can)."""
        if engine not in ("auto", "compiled", "python"):
            raise ValidationError(
                "engine", f"unknown engine {engine!r}", valid=["auto", "compiled", "python"]
            )
        can = self.packed and heuristic in COMPILED
        if engine == "compiled" and not can:
            raise ValidationError(
                "engine",
                f"the compiled search needs a state that fits 63 bits and one of {', '.join(COMPILED)}",
                valid=["auto", "python"],
            )
        if engine != "python" and can:
            return self._run_compiled(heuristic, max_expanded)
        return self._run_python(heuristic, max_expanded)

    def _run_compiled(self, heuristic: str, max_expanded: int | None) -> Plan:
        g = self.g
        kind = "critical_path" if heuristic == "zero" else heuristic  # zero: the table is unused
        cp = self._cps.get(kind)
        if cp is None:
            cp = self._cps[kind] = CriticalPath(g, self.bits, self.track, basic=kind == "critical_path_basic")
        if not self._arrays:
            self._arrays = (
                np.array(self.inmask, dtype=np.int64),
                np.array(self.infield, dtype=np.int64),
                np.array(g.necessary, dtype=np.bool_),
                cp.pm_arr,
            )
        t0 = time.perf_counter()
        best, h0, expanded, generated, parents, rows, status = kernels.astar_packed(
            cp.table,
            self.bits,
            self.track,
            self.prune,
            heuristic != "zero",
            -1 if max_expanded is None else max_expanded,
            self.start_code,
            self.start_mask,
            *self._arrays,
        )
        elapsed = time.perf_counter() - t0
        if status[0] == 2:
            raise PlanningError(f"search stopped after {max_expanded} expanded states")
        if status[0] == 1:
            raise PlanImpossible(g.problem.goal, ["the search exhausted every reachable state"])
        steps = []
        for row, parent in zip(rows.tolist(), parents.tolist(), strict=True):
            assigns = []
            for w, a in enumerate(row):
                if a < 0:
                    continue
                c, need = next((c, n) for w2, c, n in self.options(a, parent) if w2 == w)
                assigns.append(self._assignment(w, a, c, need))
            steps.append(Step(tuple(assigns)))
        return Plan(
            float(best),
            tuple(steps),
            int(expanded),
            int(generated),
            elapsed,
            heuristic,
            float(h0),
            g.hand_over,
        )

    def _assignment(self, w: int, a: int, cost: float, need: bool) -> Assignment:
        g = self.g
        act = g.problem.action(g.action_names[a])
        return Assignment(g.agents[w], act.name, cost, need, act.inputs, act.output)

    def _run_python(self, heuristic: str = "critical_path", max_expanded: int | None = None) -> Plan:
        g = self.g
        h = make_heuristic(g, heuristic, self.bits, self.track)
        t0 = time.perf_counter()
        goal_bit = 1 << g.goal
        code0, mask0 = self.start_code, self.start_mask
        h0 = h(code0, mask0)
        # h lazily, in stages that bound it from below: the cheap terms, then (where the bound has
        # a pairing term) the pairing bound with one last step, then the whole bound; a state's
        # stage is how many of them are known (hcache: code → (stage, h))
        evals: list[Heuristic] = [h]
        if isinstance(h, CriticalPath) and h.staged:
            evals = [h.cheap, h.middle, h] if h.deep else [h.cheap, h]
        top = len(evals)
        hcache: dict[int, tuple[int, float]] = {code0: (top, h0)}
        g_best: dict[int, float] = {code0: 0.0}
        parent: dict[int, tuple[int, tuple[tuple[int, int, float, bool], ...]]] = {}
        closed: set[int] = set()
        tie = itertools.count()
        # (key, -g, tie, g, code, mask)
        open_: list[tuple[float, float, int, float, int, int]] = [(h0, 0.0, next(tie), 0.0, code0, mask0)]
        expanded = generated = 0
        goal_code = -1
        while open_:
            key, _, _, gc, code, mask = heapq.heappop(open_)
            if code in closed or gc > g_best[code]:
                continue
            if mask & goal_bit:
                goal_code = code
                break
            stage, hv = hcache.get(code, (0, 0.0))
            pushed = False
            while stage < top:  # the next stage only while the state is still at the top
                hv = evals[stage](code, mask)
                stage += 1
                hcache[code] = (stage, hv)
                if gc + hv > key:
                    heapq.heappush(open_, (gc + hv, -gc, next(tie), gc, code, mask))
                    pushed = True
                    break
            if pushed:
                continue
            closed.add(code)
            expanded += 1
            if max_expanded is not None and expanded > max_expanded:
                raise PlanningError(f"search stopped after {max_expanded} expanded states")
            f_here = gc + hv
            for c, code2, mask2, step in self.successors(code, mask):
                generated += 1
                g2 = gc + c
                if g2 < g_best.get(code2, INF) and code2 not in closed:
                    g_best[code2] = g2
                    parent[code2] = (code, step)
                    stage2, hv2 = hcache.get(code2, (0, 0.0))
                    f2 = g2 + hv2 if stage2 == top else max(f_here, g2 + hv2)
                    heapq.heappush(open_, (f2, -g2, next(tie), g2, code2, mask2))
        elapsed = time.perf_counter() - t0
        if goal_code < 0:
            raise PlanImpossible(g.problem.goal, ["the search exhausted every reachable state"])
        steps: list[Step] = []
        c = goal_code
        while c != code0:
            prev, st = parent[c]
            steps.append(Step(tuple(self._assignment(w, a, cost, need) for w, a, cost, need in sorted(st))))
            c = prev
        steps.reverse()
        return Plan(g_best[goal_code], tuple(steps), expanded, generated, elapsed, heuristic, h0, g.hand_over)
