"""Admissible, consistent heuristics for the team-level search (pure maths, no I/O).

A search state s is the set of present items and, for each built one, its builder. One step
assigns actions to distinct agents; it costs ``C = max_k (c(w_k, a_k) + hand_over·need_k)``. A
heuristic ``h(s)`` must never exceed the cheapest remaining cost (admissible) and must satisfy
``h(s) ≤ C + h(s')`` for every step s → s' (consistent), so that A* with a closed set returns an
optimal plan the first time it expands the goal.

``critical_path`` (the default) is the maximum of the four lower bounds below — (1) a
critical-path bound that knows who must hand what over, (2) total work / n_agents, (3) the goal's
own action plus the other necessary actions grouped into steps, (4) for two agents the pairing
bound with its last-step term (4b) — rounded up to the problem's cost quantum.
``critical_path_basic`` is the bound before (3) took the goal's action apart and before (4) and
the rounding: kept as the benchmarks' baseline.

(1) and (2) are ``A_s(goal)`` and ``AW_s(goal) / n_agents``. Over items in topological order,
for each agent w:

    B_s(w, i) = 0 if i is present and w built it (or nobody did: an atomic part, or builders
              do not matter because hand_over = 0);  ∞ if i is present and built by another
              agent, or i is an atomic part that is not present; otherwise
              min over actions a → i that w can do of
                 c(w, a) + min( hand_over + max_{j ∈ inputs(a)} A_s(j),
                                max_{j ∈ inputs(a)} B_s(w, j)  [only if no atomic input is
                                                                 outside w's reach] )
    A_s(i)    = 0 if i is present, else min_w B_s(w, i)

and BW_s, AW_s the same with ``Σ_j`` in place of ``max_j``.

*Admissible.* Take the cheapest real plan from s and the derivation tree T of the goal it builds
(each item is built once: inputs are part-disjoint), each action labelled with its agent. An
assignment without a hand-over has every built input built by its own agent and every atomic
input within reach; one with a hand-over costs c + hand_over. Along any chain of T the actions
run in strictly later steps (an action's inputs must be present at its step), and a step costs at
least each of its assignments. By induction up the tree, the steps on the heaviest chain below
an item i that w builds cost at least B_s(w, i), so the plan costs at least A_s(goal). Each step
also holds at most n_agents assignments, so it costs at least their mean, and the plan at least
Σ_T cost / n_agents ≥ AW_s(goal) / n_agents. A maximum of lower bounds is a lower bound.

*Consistent.* Let a step of cost C take s to s', and let T' be a labelled tree attaining the
bound for s'. Its leaves are present in s'. At every leaf the step built, attach the step's
assignment that built it: its inputs are present in s, so its value in s is at most its true
cost (c, or c + hand_over), ≤ C. This is a labelled tree T for s. No action of T' consumes an
item the step consumed (that item's parts now lie in the step's output and the item graph is
acyclic, so it can never be built again), so every input of a T' action that is present in s is
still present in s' with the same builder, and T' keeps its values. A chain of T is a chain of T'
plus at most one step assignment: ``A_s(goal) ≤ A_s'(goal) + C``. For the sum,
``AW_s ≤ AW_s' + Σ_step cost ≤ AW_s' + n_step·C`` with ``n_step ≤ n_agents``. The maximum of
consistent heuristics is consistent, and h = 0 at the goal.

(3) The actions every plan needs (graph.py's ``necessary``: a needed
item with a single producer) that are not yet applied, with their static lower bounds
``lb(a) = min_w c(w, a) + hand_over·[atomic input outside w's reach]`` sorted in descending order;
the sum of every n_agents-th of them, starting with the largest. Every plan puts these actions
into steps of at most n_agents, a step costs at least the largest lb in it, and the grouping that
minimises the sum of group maxima is the sorted one — so this is a lower bound. Consistent:
grouping the step's own actions (≤ n_agents of them, each lb ≤ C) as one extra group shows
``P(s) ≤ P(s') + C``. The goal's own action r, if every plan needs it, is taken out of the
grouping and added alone: ``P(s) = lb(r) + group(rest)``. Admissible: every other necessary
action's output is needed, so it is an input (or inside an input) of a later necessary action,
up to r; each is therefore done strictly before r's step, and r's step holds no other necessary
action. It is never below the grouping of all (r alone is one grouping of them). Consistent:
a step without r is the case above; a step that does r starts from a state where r's inputs
are present, so every other necessary action is applied and ``P(s) = lb(r) ≤ C``.

(4) The pairing bound, for exactly two agents that can act. Let R be the necessary actions not
yet applied (r included). For a ≠ b with disjoint output part sets let ``pair(a, b)`` be the
cheaper of the two ways to give them to the two agents (``max`` of the static lower bounds
``c(w, a) + hand_over·[atomic input outside w's reach]``), and ``one(a) = lb(a)``. Two
necessary actions whose outputs share parts cannot share a step: in a derivation tree two items'
part sets are disjoint or nested, and nested means one is built from (an item holding) the
other. So every plan from s partitions R into steps of one action (cost ≥ one) or two actions
with disjoint outputs done by distinct agents (cost ≥ pair): the plan costs at least the
cheapest such partition M(s). M is a minimum-weight matching, computed here by its bipartite
relaxation: ``L(s) = min over permutations π of R of Σ_a w(a, π(a))`` with ``w(a, a) = one(a)``,
``w(a, b) = pair(a, b)/2`` (∞ where they cannot pair). A partition is a permutation made of
fixed points and swaps of the same total, so ``L ≤ M``: admissible. Consistent: the step's
necessary actions (at most two, with distinct agents and disjoint outputs) form one group of
cost ≤ C; adding it (a fixed point or a swap) to an optimal permutation for s' gives one for s,
so ``L(s) ≤ L(s') + C``. L is computed by the Hungarian method (O(|R|³)) in the kernel and
by ``scipy.optimize.linear_sum_assignment`` in the Python twin.

(4b) The last-step term of the pairing bound. The relaxation above ignores precedence: it may
pair each child of the goal's action r with a descendant of the other child, a cycle no plan can
realise, and this is where most of its gap to the optimum lies on binary assemblies. Let r be
necessary and still to do, and K the children of r in the tree of necessary actions (the
necessary producers of r's inputs) not yet applied. If K is empty the term is L(s) as above;
else it is

    one(r) + min over S of ( cost(S) + L(s; R without r and S) )

over the possible last steps S before r's: each {c} (c ∈ K, ``cost = one(c)``) and each {c, d}
⊆ K whose outputs are disjoint and that two distinct agents can do (``cost = pair(c, d)``), with
L(s; X) the relaxation over X only. *Admissible*: r is the last step of every plan and holds no
other necessary action (every other one is below it). Let S* be the necessary actions in the
last step, before r's, that holds an action of K. S* ⊆ K: any other necessary action in it lies
below some c ∈ K, which is done in that step or earlier, so it would be done before its
ancestor. S* is one of the S (at most two actions, distinct agents), its step costs at least
cost(S*), and the remaining necessary actions lie in other steps, which cost at least
L(s; R without r and S*) — a partition of them into singles and pairs. *Consistent*: let a step
of cost C apply the necessary actions N to reach s', and S' be the minimiser for s'. If r ∈ N
the remaining set was {r} and the term is one(r) ≤ C. If s' still has children of r to do, S'
is a candidate for s (K shrinks only), and L(s; R without r and S') ≤ L(s'; R' without r and S') + C
(N is one group of cost ≤ C, as for L). If s' has none, the step applied every child left in
s, S = N ∩ K is a candidate with cost(S) ≤ C and nothing else remaining below r, so the term
is at most one(r) + C = h(s') + C. It is never below L(s): one(r) + L(R without r) = L(s), and
adding S back as fixed points or a swap shows ``L(R without r) ≤ cost(S) + L(R without r and S)``.
*Two last steps* (``LAST_STEPS = 2``, the default): the same argument one level down. Once S is
done, the last step before S's that holds a remaining necessary action holds only *roots* of
what is left (actions none of whose remaining ancestors below r are left: the children of r not
in S and the remaining children of S's actions), at most two of them that can pair. So

    one(r) + min over S, then S2 ⊆ the roots left after S, of
             ( cost(S) + cost(S2) + L(s; R without r, S and S2) )

(with the L term alone when S was all that remained) is a lower bound too. Consistent by the
same construction: the roots of s' are the roots of s less the step's actions (an action whose
parent the step applied would have to be applied already), so the minimising sequence (S', S2')
for s' is a valid sequence for s, and the last L grows by at most C. It is at least the
one-step term: L(s; X) ≤ cost(S2) + L(s; X without S2) for every S2 ⊆ X. The search evaluates
it lazily, as a third stage after the one-step term (a lower bound on it).
The kernel warm-starts each L(s; R without r and …) from the state's own L(s) solution and
tries the cases in the order of a lower bound from those duals.

*Rounding.* If every cost and the hand-over time are multiples of 1/k (k a power of two, so the
arithmetic is exact), every step and every plan costs a multiple of 1/k, and ``⌈h·k⌉/k`` is
still a lower bound. It stays consistent: ``h(s) ≤ C + h(s')`` with C a multiple of 1/k gives
``⌈h(s)k⌉ ≤ Ck + ⌈h(s')k⌉``. A maximum of consistent heuristics is consistent.

*Stages.* (4) costs O(|R|³), the rest O(actions × agents). The search evaluates h lazily:
first without (4) — a lower bound of h, so a valid key — then, only if that does not already move
the state behind the top of the open list, (4) with one last step, then with two (search.py).

``thesis`` is eq. 2.20 turned to the assembly direction: every step at most multiplies the size of
the largest present sub-assembly by the largest arity k of an action (2 for the thesis's binary
joins), so at least ``n_min = max(1, ⌈log_k(|goal| / max size)⌉)`` steps remain, each costing at
least the smallest lb of any action that can still be applied (its output is absent and no present
item straddles it). Consistent: n_min falls by at most one per step, that minimum never falls (an
action that became impossible stays so), and the step holds such an action, so
``n·m − (n−1)·m' ≤ m ≤ C``. It is here as the baseline the benchmarks compare against.
``zero`` (h = 0) turns A* into uniform-cost search.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from mios.errors import ValidationError
from mios.planning import kernels
from mios.planning.graph import INF, Graph

Heuristic = Callable[[int, int], float]  # h(code, mask)
HEURISTICS = ("critical_path", "critical_path_basic", "thesis", "zero")
LAST_STEPS = 2  # how many last steps before the goal's action the last-step bound (4b) looks at


def _lb_table(g: Graph) -> list[float]:
    """Static lb(a) = min_w c(w, a) + hand_over·[atomic input outside w's reach]."""
    lb = []
    for a in range(g.n_actions):
        lb.append(min(g.cost[w][a] + (g.hand_over if g.static_need[w][a] else 0.0) for w in g.capable[a]))
    return lb


def make_heuristic(g: Graph, kind: str, bits: int, track_builders: bool) -> Heuristic:
    """h(code, mask) for states encoded with ``bits`` bits per item (see search.py)."""
    if kind == "zero":
        return lambda code, mask: 0.0
    if kind == "thesis":
        return _thesis(g)
    if kind in ("critical_path", "critical_path_basic"):
        return CriticalPath(g, bits, track_builders, basic=kind == "critical_path_basic")
    raise ValidationError("heuristic", f"unknown heuristic {kind!r}", valid=list(HEURISTICS))


def cost_scale(g: Graph) -> float:
    """``k`` such that every cost and the hand-over time are multiples of 1/k, for a power of two
    k ≤ 1024 (exact in floating point), else 0: then every plan's cost is a multiple of 1/k too."""
    values = [c for row in g.cost for c in row if c < INF] + [g.hand_over]
    k = 1
    while k <= 1024:
        if all(float(v * k).is_integer() for v in values):
            return float(k)
        k *= 2
    return 0.0


def _low_part(masks: np.ndarray) -> np.ndarray:
    """The index of each mask's lowest set bit (its lowest part)."""
    return np.array([(m & -m).bit_length() - 1 for m in masks.tolist()], dtype=np.int64)


PAIR_NEVER = kernels.PAIR_NEVER  # the pairing table's entry for two actions that cannot share a step


def _pairing_table(g: Graph, acts: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Output part masks of ``acts`` and the pairing bound's weights: w[i, i] = the cheapest
    way to do action i, w[i, j] = half the cheaper of the two ways to give i and j to the two
    agents, ``PAIR_NEVER`` where their outputs share parts (one needs the other's output) or no
    two distinct agents can do them."""
    lbw = [
        [g.cost[w][a] + (g.hand_over if g.static_need[w][a] else 0.0) for a in range(g.n_actions)]
        for w in range(g.n_agents)
    ]
    agents = [w for w in range(g.n_agents) if any(c < INF for c in g.cost[w])]
    masks = np.array([g.part_mask[g.output[a]] for a in acts], dtype=np.int64)
    n = len(acts)
    wt = np.full((n, n), PAIR_NEVER)
    for x, a in enumerate(acts):
        wt[x, x] = min(lbw[w][a] for w in agents)
        for y, b in enumerate(acts):
            if x == y or masks[x] & masks[y]:
                continue
            best = min(max(lbw[w][a], lbw[v][b]) for w in agents for v in agents if v != w)
            if best < INF:
                wt[x, y] = best / 2.0
    return masks, wt


class CriticalPath:
    """The ``critical_path`` bound; ``compiled=False`` runs the plain-Python twin of the kernel;
    ``basic=True`` is the bound before the pairing term, the goal action's own step and the
    rounding (``critical_path_basic``, kept as a baseline for the benchmarks)."""

    def __init__(
        self, g: Graph, bits: int, track_builders: bool, compiled: bool = True, basic: bool = False
    ) -> None:
        self.g = g
        self.bits = bits
        self.field = (1 << bits) - 1
        self.track = track_builders
        self.compiled = compiled
        self.n_eff = float(max(1, sum(1 for w in range(g.n_agents) if any(c < INF for c in g.cost[w]))))
        self.scale = 0.0 if basic else cost_scale(g)
        kin = max((len(i) for i in g.inputs), default=1)
        act_out = np.array(g.output, dtype=np.int64)
        act_in = np.full((g.n_actions, kin), -1, dtype=np.int64)
        for a, ins in enumerate(g.inputs):
            act_in[a, : len(ins)] = ins
        cost = np.array(g.cost, dtype=np.float64).reshape(g.n_agents, g.n_actions)
        sneed = np.array(g.static_need, dtype=np.bool_).reshape(g.n_agents, g.n_actions)
        # the actions every plan still needs, lb descending, by the part masks of their outputs
        # (an action is applied once a present item holds all of its output's parts); the goal's
        # own action (if every plan needs it) apart: it is alone in the last step
        lb = _lb_table(g)
        nec = [a for a in range(g.n_actions) if g.necessary[a]]
        root = [] if basic else [a for a in nec if g.output[a] == g.goal]
        self.root_lb = lb[root[0]] if root else 0.0
        nec = sorted((a for a in nec if a not in root), key=lambda a: -lb[a])
        if len(g.problem.parts) > 62:  # part masks must fit an int64
            nec, self.root_lb = [], 0.0
        self.nec_out_mask = np.array([g.part_mask[g.output[a]] for a in nec], dtype=np.int64)
        self.nec_lb = np.array([lb[a] for a in nec], dtype=np.float64)
        self.part_mask = g.part_mask
        # two agents: the pairing bound over every necessary action, the goal's included
        self.m_mask, self.m_w = _pairing_table(
            g, [*nec, *root] if self.n_eff == 2 and nec and not basic else []
        )
        # the last-step bound (4b): the goal's action in the table, every table action's
        # necessary children (the necessary producers of its inputs), how many last steps
        self.m_root = len(nec) if len(self.m_mask) and root else -1
        table = [*nec, *root] if self.m_root >= 0 else []
        pos = {a: x for x, a in enumerate(table)}
        self.m_child = np.full((max(len(table), 1), kin), -1, dtype=np.int64)
        for x, a in enumerate(table):
            for z, j in enumerate(g.inputs[a]):
                if len(g.producers[j]) == 1 and g.producers[j][0] in pos:
                    self.m_child[x, z] = pos[g.producers[j][0]]
        self.last_steps = LAST_STEPS
        # small graphs: the state fits two int64s and the kernel decodes it itself
        self.packed = bits * g.n_items < 63 and g.n_items < 63
        self.pm_arr = np.array(g.part_mask if len(g.problem.parts) <= 62 else [0] * g.n_items, dtype=np.int64)
        self.table = (
            g.goal,
            float(g.hand_over),
            self.n_eff,
            float(self.root_lb),
            self.scale,
            act_out,
            act_in,
            cost,
            sneed,
            self.nec_out_mask,
            self.nec_lb,
            np.empty(g.n_items),  # scratch: A, AW, B, BW
            np.empty(g.n_items),
            np.empty((g.n_agents, g.n_items)),
            np.empty((g.n_agents, g.n_items)),
            self.m_mask,
            self.m_w,
            _low_part(self.nec_out_mask),
            _low_part(self.m_mask),
            np.zeros(64, dtype=np.int64),  # scratch: owners of parts
            *kernels.pairing_workspace(len(self.m_mask)),  # scratch: the Hungarian method
            self.m_root,
            self.m_child,
            self.last_steps,
        )
        self._scratch = tuple(np.empty(g.n_items, dtype=np.int64) for _ in range(3))
        if compiled:  # load (or compile) the kernel now, outside any timed search
            self(0, 0)

    def decode(self, code: int, mask: int) -> tuple[list[int], list[int]]:
        present: list[int] = []
        builder: list[int] = []
        m = mask
        b, f = self.bits, self.field
        while m:
            low = m & -m
            i = low.bit_length() - 1
            present.append(i)
            v = (code >> (b * i)) & f if self.track else 1
            builder.append(v - 2 if v >= 2 else -1)
            m ^= low
        return present, builder

    @property
    def staged(self) -> bool:
        """The bound has a dear term (pairing) that :meth:`cheap` leaves out."""
        return len(self.m_mask) > 0

    @property
    def deep(self) -> bool:
        """The pairing term looks at more than one last step (:meth:`middle` looks at one)."""
        return self.staged and self.m_root >= 0 and self.last_steps > 1

    def cheap(self, code: int, mask: int) -> float:
        """The bound without the pairing term (a lower bound on it, as cheap as it comes)."""
        return self(code, mask, 0)

    def middle(self, code: int, mask: int) -> float:
        """The bound with one last step in the pairing term (a lower bound on the whole)."""
        return self(code, mask, 1)

    def __call__(self, code: int, mask: int, depth: int = -1) -> float:
        """The bound; ``depth`` 0 leaves out the pairing term, 1 looks at one last step before
        the goal's action, -1 (the default) at ``last_steps``."""
        g = self.g
        if depth < 0:
            depth = self.last_steps
        if mask >> g.goal & 1:
            return 0.0
        if self.compiled and self.packed:
            return float(
                kernels.state_bound(
                    self.table, code, mask, self.bits, self.track, self.pm_arr, *self._scratch, depth
                )
            )
        present, builder = self.decode(code, mask)
        if not self.compiled:
            return self.python(present, builder, depth)
        pms = [self.part_mask[i] for i in present] if len(self.nec_lb) else []
        return float(
            kernels.critical_path_bound(
                self.table,
                np.array(present, dtype=np.int64),
                np.array(builder, dtype=np.int64),
                np.array(pms, dtype=np.int64),
                depth,
            )
        )

    def python(self, present: list[int], builder: list[int], depth: int = -1) -> float:
        """The kernel's definition in plain Python (the reference the kernel is tested against)."""
        g = self.g
        if depth < 0:
            depth = self.last_steps
        nw, ho = g.n_agents, g.hand_over
        A = [INF] * g.n_items
        AW = [INF] * g.n_items
        B = [[INF] * g.n_items for _ in range(nw)]
        BW = [[INF] * g.n_items for _ in range(nw)]
        for i, b in zip(present, builder, strict=True):
            A[i] = AW[i] = 0.0
            for w in range(nw):
                if b < 0 or b == w:
                    B[w][i] = BW[w][i] = 0.0
        for a, o in enumerate(g.output):
            ins = g.inputs[a]
            m_a = max(A[j] for j in ins)
            if m_a == INF:
                continue
            s_a = sum(AW[j] for j in ins)
            for w in g.capable[a]:
                c = g.cost[w][a]
                b1, bw1 = c + ho + m_a, c + ho + s_a
                if not g.static_need[w][a]:
                    b1 = min(b1, c + max(B[w][j] for j in ins))
                    bw1 = min(bw1, c + sum(BW[w][j] for j in ins))
                B[w][o] = min(B[w][o], b1)
                BW[w][o] = min(BW[w][o], bw1)
                A[o] = min(A[o], b1)
                AW[o] = min(AW[o], bw1)
        if A[g.goal] == INF:
            return INF
        h = max(A[g.goal], AW[g.goal] / self.n_eff)
        per = int(self.n_eff)
        pms = [self.part_mask[i] for i in present]
        remaining = [
            float(lb)
            for om, lb in zip(self.nec_out_mask.tolist(), self.nec_lb.tolist(), strict=True)
            if not any(om & pm == om for pm in pms)
        ]
        h = max(h, self.root_lb + sum(remaining[::per]))
        if depth > 0 and len(self.m_mask):
            from scipy.optimize import linear_sum_assignment

            def matching(among: set[int]) -> float:
                keep = sorted(among)
                if not keep:
                    return 0.0
                sub = self.m_w[np.ix_(keep, keep)]
                rows, cols = linear_sum_assignment(sub)
                return float(sub[rows, cols].sum())

            left = {x for x, om in enumerate(self.m_mask.tolist()) if not any(om & pm == om for pm in pms)}
            hm = matching(left)
            r = self.m_root
            if r in left:  # (4b): the last steps before the goal's action
                kids = {c for c in self.m_child[r].tolist() if c in left}
                if kids:
                    hm = float(self.m_w[r, r]) + self._last_steps(left - {r}, kids, depth, matching)
            h = max(h, hm)
        if self.scale > 0:
            h = math.ceil(h * self.scale - 1e-9) / self.scale
        return h

    def _last_steps(
        self, rest: set[int], roots: set[int], depth: int, matching: Callable[[set[int]], float]
    ) -> float:
        """min over the possible last steps S ⊆ roots (one action, or two that can pair) of
        cost(S) + the same over the roots once S is done (``depth`` levels), at the bottom the
        pairing bound of what is left (``matching(actions)``)."""
        mw = self.m_w
        order = sorted(roots)
        lasts: list[tuple[int, ...]] = [(c,) for c in order]
        lasts += [(c, d) for c in order for d in order if c < d and mw[c, d] < PAIR_NEVER]
        best = INF
        for z in lasts:
            step = float(mw[z[0], z[0]] if len(z) == 1 else 2.0 * mw[z[0], z[1]])
            left = rest - set(z)
            if depth > 1:
                below = (roots - set(z)) | {c for q in z for c in self.m_child[q].tolist() if c in left}
                value = self._last_steps(left, below, depth - 1, matching) if below else 0.0
            else:
                value = matching(left)
            best = min(best, step + value)
        return best


def _thesis(g: Graph) -> Heuristic:
    lb = _lb_table(g)
    sizes = [bin(m).count("1") for m in g.part_mask]
    n_goal = sizes[g.goal]
    arity = max(2, max((len(i) for i in g.inputs), default=2))
    # actions in order of increasing lb: the first not yet applied gives the minimum
    by_lb = sorted(range(g.n_actions), key=lambda a: lb[a])
    out, pm, n_items = g.output, g.part_mask, g.n_items

    def h(code: int, mask: int) -> float:
        if mask >> g.goal & 1:
            return 0.0
        largest = 1
        m = mask
        while m:
            low = m & -m
            s = sizes[low.bit_length() - 1]
            if s > largest:
                largest = s
            m ^= low
        n_min = max(1, math.ceil(math.log(n_goal / largest, arity) - 1e-12))
        present = [pm[i] for i in range(n_items) if mask >> i & 1]
        for a in by_lb:  # the cheapest action that can still be applied
            o = out[a]
            if mask >> o & 1:
                continue
            po = pm[o]
            if any(x & po and x & ~po for x in present):  # a present item straddles its output
                continue
            return n_min * lb[a]
        return 0.0

    return h
