"""The planner's compiled kernels (numba, cached on disk): the heuristic and the packed A*.

Pure maths on arrays; the definitions, and the proof that the bound is admissible and
consistent, are in :mod:`mios.planning.heuristics`; the search is :mod:`mios.planning.search`'s
(the tests check that both find the same cost with the same numbers of expanded and generated
states, and that the bound equals its plain-Python twin).

Every call site of the bound passes the same *table* ``ht`` (built once per graph by
``heuristics.CriticalPath``)::

    ht = (goal, hand_over, n_eff, root_lb, scale,
          act_out, act_in, cost, sneed, nec_out_mask, nec_lb, A, AW, B, BW, m_mask, m_w,
          nec_low, m_low, owner, wi, wf, m_root, m_child, last_steps)

(A, AW, B, BW, owner, wi and wf are scratch: a table serves one search at a time.)

The packed search keeps its states in flat arrays: an open-addressing hash table (state code →
slot), per-slot g, h, closed flag, parent and step, and a binary heap of (f, g, tie, slot) rows
in four parallel arrays. No Python objects are touched inside the loop.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from mios.jit import JIT_OPTIONS

nb: Any = numba  # numba's decorators are untyped for mypy

_JIT = JIT_OPTIONS
# small helpers on the search's hot path are inlined into their callers, and the hot loop keeps
# its arrays in plain variables: passing or returning arrays (and tuples of them) costs atomic
# reference-count updates, which were half of the search's time
_INLINE = {**_JIT, "inline": "always"}

# the index of a power of two x < 2**63: _DEBRUIJN_INDEX[((x * _DEBRUIJN) >> 58) & 63] (int64 wraps)
_DEBRUIJN = 0x03F79D71B4CB0A89
_DEBRUIJN_INDEX = np.zeros(64, dtype=np.int64)
for _k in range(63):
    _DEBRUIJN_INDEX[(((1 << _k) * _DEBRUIJN) % (1 << 64)) >> 58] = _k

PAIR_NEVER = 1e12  # the pairing table's entry for two actions that cannot share a step
_EMPTY = -1  # hash-table key of an empty cell (state codes are ≥ 0)


@nb.njit(**_INLINE)
def critical_path_bound(
    ht: Any,
    present: np.ndarray,  # (k,) int64 present items
    builder: np.ndarray,  # (k,) int64 their builders (-1 = none that matters)
    present_mask: np.ndarray,  # (k,) int64 part masks of the present items
    depth: int,  # 0: leave out the (dearer) pairing bound; else its last steps looked at (4b)
) -> float:
    """max(critical path, total work / n_eff, root + grouped necessary actions, pairing bound),
    rounded up to the problem's cost quantum (see heuristics.py)."""
    goal, hand_over, n_eff, root_lb, scale = ht[0], ht[1], ht[2], ht[3], ht[4]
    act_out, act_in, cost, sneed, nec_out_mask, nec_lb = ht[5], ht[6], ht[7], ht[8], ht[9], ht[10]
    A, AW, B, BW, m_mask, m_w, nec_low = ht[11], ht[12], ht[13], ht[14], ht[15], ht[16], ht[17]
    inf = np.inf
    n_items = A.shape[0]
    nw = cost.shape[0]
    # without a hand-over cost, "w builds it all itself" is never cheaper than the plain chain
    # (A ≤ B): B and BW are then left out
    nwb = nw if hand_over > 0.0 else 0
    for i in range(n_items):
        A[i] = inf
        AW[i] = inf
        for w in range(nwb):
            B[w, i] = inf
            BW[w, i] = inf
    for k in range(present.shape[0]):
        i = present[k]
        if i == goal:
            return 0.0
        A[i] = 0.0
        AW[i] = 0.0
        b = builder[k]
        for w in range(nwb):
            if b < 0 or b == w:
                B[w, i] = 0.0
                BW[w, i] = 0.0
    kin = act_in.shape[1]
    for a in range(act_out.shape[0]):
        o = act_out[a]  # a present o is never lowered: its producers' inputs are all absent (∞)
        m_a = 0.0
        s_a = 0.0
        for x in range(kin):
            j = act_in[a, x]
            if j < 0:
                break
            if A[j] > m_a:
                m_a = A[j]
            s_a += AW[j]
        if m_a == inf:
            continue
        for w in range(nw):
            c = cost[w, a]
            if c == inf:
                continue
            b1 = c + hand_over + m_a
            bw1 = c + hand_over + s_a
            if nwb > 0 and not sneed[w, a]:
                m_b = 0.0
                s_b = 0.0
                for x in range(kin):
                    j = act_in[a, x]
                    if j < 0:
                        break
                    if B[w, j] > m_b:
                        m_b = B[w, j]
                    s_b += BW[w, j]
                if c + m_b < b1:
                    b1 = c + m_b
                if c + s_b < bw1:
                    bw1 = c + s_b
            if nwb > 0:
                if b1 < B[w, o]:
                    B[w, o] = b1
                if bw1 < BW[w, o]:
                    BW[w, o] = bw1
            if b1 < A[o]:
                A[o] = b1
            if bw1 < AW[o]:
                AW[o] = bw1
    h = A[goal]
    if h == inf:
        return inf
    hw = AW[goal] / n_eff
    if hw > h:
        h = hw
    # the goal's own action alone in the last step, then the other actions every plan still
    # needs, lb descending, in groups of n_eff (the sorted grouping minimises Σ group maxima)
    per = int(n_eff)
    k = 0
    hp = root_lb
    owner = _owners_into(present_mask, ht[19])
    for x in range(nec_out_mask.shape[0]):
        om = nec_out_mask[x]
        if owner[nec_low[x]] & om == om:  # applied: a present item holds all of its output's parts
            continue
        if k % per == 0:
            hp += nec_lb[x]
        k += 1
    if hp > h:
        h = hp
    if depth > 0 and m_mask.shape[0] > 0:  # two agents: the pairing bound (heuristics.py)
        hm = pairing_bound(m_mask, m_w, ht[18], owner, ht[22], ht[23], depth)
        if hm > h:
            h = hm
    return _round_up(h, scale)


@nb.njit(**_JIT)
def pairing_bound(
    m_mask: np.ndarray,
    m_w: np.ndarray,
    m_low: np.ndarray,
    owner: np.ndarray,
    m_root: int,
    m_child: np.ndarray,
    depth: int,
) -> float:
    """min over permutations π of the remaining necessary actions of Σ_i m_w[i, π(i)] (the
    Hungarian method, O(n³)): m_w[i, i] is action i alone, m_w[i, j] half the cheaper of the two
    ways to do i and j together (a huge value where they cannot share a step). With the goal's
    action ``m_root`` (-1 = none) and the necessary children ``m_child[x]`` of every action (table
    indices, -1 = none), the last-step bound of heuristics.py (4b): the minimum over the possible
    sequences of ``depth`` (1 or 2) last steps before the goal's action of one(root) + their
    costs + the pairing bound of the rest."""
    r = m_mask.shape[0]
    wi, wf = pairing_workspace(r)
    u, v, p = np.zeros(r), np.zeros(r), np.full(r, -1, dtype=np.int64)
    u2, v2, p2 = np.empty(r), np.empty(r), np.empty(r, dtype=np.int64)
    excl = np.zeros(r, dtype=np.bool_)
    plain = pairing_warm(m_mask, m_w, m_low, owner, u, v, p, False, u2, v2, p2, wi, wf, excl)
    if m_root < 0 or owner[m_low[m_root]] & m_mask[m_root] == m_mask[m_root]:
        return plain
    excl[m_root] = True
    roots = np.zeros(r, dtype=np.bool_)
    any_root = False
    for z in range(m_child.shape[1]):
        c = m_child[m_root, z]
        if c >= 0 and owner[m_low[c]] & m_mask[c] != m_mask[c]:
            roots[c] = True
            any_root = True
    if not any_root:
        return plain
    best = np.inf
    for a in range(r):  # the last step before the goal's action: {a} or {a, b}
        if not roots[a]:
            continue
        for b in range(a, r):
            if not roots[b] or (b != a and m_w[a, b] >= PAIR_NEVER):
                continue
            step = m_w[a, a] if b == a else 2.0 * m_w[a, b]
            excl[a] = True
            excl[b] = True
            if depth > 1:  # the step before it: from the roots once {a, b} is done
                below = roots.copy()
                below[a] = False
                below[b] = False
                for q in (a, b):
                    for z in range(m_child.shape[1]):
                        c = m_child[q, z]
                        if c >= 0 and owner[m_low[c]] & m_mask[c] != m_mask[c]:
                            below[c] = True
                rest = np.inf
                for c in range(r):
                    if not below[c]:
                        continue
                    for d in range(c, r):
                        if not below[d] or (d != c and m_w[c, d] >= PAIR_NEVER):
                            continue
                        step2 = m_w[c, c] if d == c else 2.0 * m_w[c, d]
                        excl[c] = True
                        excl[d] = True
                        m = pairing_warm(m_mask, m_w, m_low, owner, u, v, p, False, u2, v2, p2, wi, wf, excl)
                        excl[c] = False
                        excl[d] = False
                        if step2 + m < rest:
                            rest = step2 + m
                if rest == np.inf:  # nothing left below: {a, b} was all that remained
                    rest = 0.0
            else:
                rest = pairing_warm(m_mask, m_w, m_low, owner, u, v, p, False, u2, v2, p2, wi, wf, excl)
            excl[a] = False
            excl[b] = False
            if step + rest < best:
                best = step + rest
    return m_w[m_root, m_root] + best


@nb.njit(**_JIT)
def pairing_workspace(r: int) -> tuple[np.ndarray, np.ndarray]:
    """Scratch for :func:`pairing_warm` over r actions (so that it allocates nothing)."""
    return np.zeros((6, r + 1), dtype=np.int64), np.zeros((3, r + 1))


@nb.njit(**_JIT)
def pairing_warm(
    m_mask: np.ndarray,
    m_w: np.ndarray,
    m_low: np.ndarray,  # (R,) the lowest part of each action's output
    owner: np.ndarray,  # per part: the part mask of the present item holding it (see _owners)
    pu: np.ndarray,  # a state's optimal duals and matching, by necessary-action index (R,)
    pv: np.ndarray,
    pp: np.ndarray,  # pp[j]: the action matched to column j, -1 = none
    warm: bool,  # start from pu, pv, pp (a state whose remaining actions include these)
    out_u: np.ndarray,  # (R,) this state's duals and matching, same indexing
    out_v: np.ndarray,
    out_p: np.ndarray,
    wi: np.ndarray,  # scratch (pairing_workspace)
    wf: np.ndarray,
    excl: np.ndarray,  # (R,) bool: actions left out
) -> float:
    """The pairing bound's Hungarian method over the remaining actions except ``excl``,
    optionally warm-started from a predecessor's solution: its duals, restricted to the actions
    still in, stay feasible and its matched pairs tight, so only the rows whose partner is gone
    are augmented again (one Hungarian step each). The predecessor's solution must cover every
    action in (it was over a superset)."""
    big = m_mask.shape[0]
    r = wi[0]
    loc = wi[1]  # global index → 1-based local row/column, 0 = applied
    n = 0
    for x in range(big):
        om = m_mask[x]
        out_p[x] = -1
        loc[x] = 0
        if owner[m_low[x]] & om != om and not excl[x]:  # not applied, not left out
            r[n] = x
            n += 1
            loc[x] = n
    if n == 0:
        return 0.0
    inf = np.inf
    u = wf[0]
    v = wf[1]
    minv = wf[2]
    p = wi[2]  # p[j]: the row matched to column j (1-based, 0 = none)
    way = wi[3]
    used = wi[4]
    matched = wi[5]
    for j in range(n + 1):
        u[j] = 0.0
        v[j] = 0.0
        p[j] = 0
        way[j] = 0
        matched[j] = 0
    if warm:
        for k in range(1, n + 1):
            x = r[k - 1]
            u[k] = pu[x]
            v[k] = pv[x]
            if pp[x] >= 0 and loc[pp[x]] > 0:
                p[k] = loc[pp[x]]
                matched[p[k]] = 1
    for i in range(1, n + 1):
        if matched[i]:
            continue
        p[0] = i
        j0 = 0
        for j in range(n + 1):
            minv[j] = inf
            used[j] = 0
        while True:
            used[j0] = 1
            i0 = p[j0]
            delta = inf
            j1 = 0
            ri = r[i0 - 1]
            for j in range(1, n + 1):
                if not used[j]:
                    cur = m_w[ri, r[j - 1]] - u[i0] - v[j]
                    if cur < minv[j]:
                        minv[j] = cur
                        way[j] = j0
                    if minv[j] < delta:
                        delta = minv[j]
                        j1 = j
            for j in range(n + 1):
                if used[j]:
                    u[p[j]] += delta
                    v[j] -= delta
                else:
                    minv[j] -= delta
            j0 = j1
            if p[j0] == 0:
                break
        while True:
            j1 = way[j0]
            p[j0] = p[j1]
            j0 = j1
            if j0 == 0:
                break
    total = 0.0
    for j in range(1, n + 1):
        total += m_w[r[p[j] - 1], r[j - 1]]
        x = r[j - 1]
        out_u[x] = u[j]
        out_v[x] = v[j]
        out_p[x] = r[p[j] - 1]
    return total


@nb.njit(**_JIT)
def _owners(present_mask: np.ndarray) -> np.ndarray:
    """Per part (of at most 63): the part mask of the present item that holds it, else 0."""
    return _owners_into(present_mask, np.empty(64, dtype=np.int64))


@nb.njit(**_INLINE)
def _owners_into(present_mask: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """:func:`_owners` into ``owner`` (64 int64), which it returns."""
    for i in range(64):
        owner[i] = 0
    for y in range(present_mask.shape[0]):
        m = present_mask[y]
        b = m
        while b:
            low = b & -b
            owner[_DEBRUIJN_INDEX[((low * _DEBRUIJN) >> 58) & 63]] = m  # the lowest bit's index
            b ^= low
    return owner


@nb.njit(**_INLINE)
def _round_up(h: float, scale: float) -> float:
    """Every plan costs a multiple of 1/scale (scale > 0): round h up to the next one."""
    if scale > 0.0:
        return np.ceil(h * scale - 1e-9) / scale
    return h


@nb.njit(**_INLINE)
def state_bound(
    ht: Any,
    code: int,  # state code (bits per item), < 2**63
    mask: int,  # presence bits, < 2**63
    bits: int,
    track: bool,
    part_mask: np.ndarray,  # (n_items,) int64 part masks (zeros if the parts do not fit)
    present: np.ndarray,  # (n_items,) int64 scratch
    builder: np.ndarray,  # (n_items,) int64 scratch
    present_mask: np.ndarray,  # (n_items,) int64 scratch
    depth: int,
) -> float:
    """The bound for a state packed into two machine integers (decoded here)."""
    field = (1 << bits) - 1
    k = 0
    for i in range(part_mask.shape[0]):
        if (mask >> i) & 1:
            present[k] = i
            v = (code >> (bits * i)) & field if track else 1
            builder[k] = v - 2 if v >= 2 else -1
            present_mask[k] = part_mask[i]
            k += 1
    return critical_path_bound(ht, present[:k], builder[:k], present_mask[:k], depth)


# -- open-addressing hash table: code → slot ---------------------------------------------------


@nb.njit(**_INLINE)
def _hash(code: int) -> int:
    x = code ^ (code >> 31)  # a splitmix-style finaliser (int64 multiplies wrap)
    x *= 0x3F58476D1CE4E5B9
    x ^= x >> 29
    x *= 0x14D049BB133111EB
    return x ^ (x >> 32)


@nb.njit(**_INLINE)
def _cell(keys: np.ndarray, code: int) -> int:
    """The cell holding ``code``, or the empty cell where it would go (linear probing)."""
    m = keys.shape[0] - 1
    i = _hash(code) & m
    while keys[i] != _EMPTY and keys[i] != code:
        i = (i + 1) & m
    return i


@nb.njit(**_INLINE)
def _cell_stamped(keys: np.ndarray, stamps: np.ndarray, stamp: int, code: int) -> int:
    """``_cell`` for a table whose cells count as empty unless stamped with ``stamp``."""
    m = keys.shape[0] - 1
    i = _hash(code) & m
    while stamps[i] == stamp and keys[i] != code:
        i = (i + 1) & m
    return i


@nb.njit(**_JIT)
def _local_table(codes: np.ndarray, n: int, stamp: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A stamped table for up to ``codes.shape[0]`` keys holding ``codes[:n]`` (row x at x)."""
    size = 4
    while size < 2 * codes.shape[0]:
        size *= 2
    keys = np.zeros(size, dtype=np.int64)
    stamps = np.full(size, -2, dtype=np.int64)
    idx = np.empty(size, dtype=np.int64)
    for x in range(n):
        c = _cell_stamped(keys, stamps, stamp, codes[x])
        keys[c], stamps[c], idx[c] = codes[x], stamp, x
    return keys, stamps, idx


@nb.njit(**_JIT)
def _rehash(keys: np.ndarray, vals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k2 = np.full(keys.shape[0] * 2, _EMPTY, dtype=np.int64)
    v2 = np.empty(keys.shape[0] * 2, dtype=np.int64)
    for i in range(keys.shape[0]):
        if keys[i] != _EMPTY:
            j = _cell(k2, keys[i])
            k2[j] = keys[i]
            v2[j] = vals[i]
    return k2, v2


# -- binary heap of (f, g, tie, slot), ordered by f, then deeper (larger g) first, then tie ------


@nb.njit(**_INLINE)
def _before(f1: float, g1: float, t1: int, f2: float, g2: float, t2: int) -> bool:
    if f1 != f2:
        return f1 < f2
    if g1 != g2:
        return g1 > g2
    return t1 < t2


@nb.njit(**_INLINE)
def _push(
    hf: np.ndarray, hg: np.ndarray, ht: np.ndarray, hs: np.ndarray, n: int, f: float, g: float, t: int, s: int
) -> int:
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if not _before(f, g, t, hf[p], hg[p], ht[p]):
            break
        hf[i], hg[i], ht[i], hs[i] = hf[p], hg[p], ht[p], hs[p]
        i = p
    hf[i], hg[i], ht[i], hs[i] = f, g, t, s
    return n + 1


@nb.njit(**_INLINE)
def _pop(hf: np.ndarray, hg: np.ndarray, ht: np.ndarray, hs: np.ndarray, n: int) -> int:
    """Remove the top row (read it before calling); returns the new size."""
    n -= 1
    f, g, t, s = hf[n], hg[n], ht[n], hs[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and _before(hf[c + 1], hg[c + 1], ht[c + 1], hf[c], hg[c], ht[c]):
            c += 1
        if not _before(hf[c], hg[c], ht[c], f, g, t):
            break
        hf[i], hg[i], ht[i], hs[i] = hf[c], hg[c], ht[c], hs[c]
        i = c
    if n > 0:
        hf[i], hg[i], ht[i], hs[i] = f, g, t, s
    return n


@nb.njit(**_JIT)
def _grow(a: np.ndarray, cap: int) -> np.ndarray:
    out = np.empty((cap, *a.shape[1:]), dtype=a.dtype)
    out[: a.shape[0]] = a
    return out


@nb.njit(**_JIT)
def astar_packed(
    ht: Any,  # the heuristic's table (module docstring)
    bits: int,
    track: bool,
    prune: bool,
    use_h: bool,
    max_expanded: int,
    start_code: int,
    start_mask: int,
    inmask: np.ndarray,  # (A,) int64 presence bits of the inputs
    infield: np.ndarray,  # (A,) int64 code fields of the inputs
    necessary: np.ndarray,  # (A,) bool
    part_mask: np.ndarray,  # (n_items,) int64
) -> tuple[float, float, int, int, np.ndarray, np.ndarray, np.ndarray]:
    """search.py's A* (same states, steps, dominance rule, lazy h and tie-breaking) for states
    that fit one int64; returns (cost, h at the start, expanded, generated, parents' codes and
    rows of agents' actions per step (−1 = idle) along the plan, status) — cost = inf and
    status[0] = 1 if no plan, status[0] = 2 if stopped at ``max_expanded``."""
    goal, hand_over = ht[0], ht[1]
    act_out, act_in, cost, sneed = ht[5], ht[6], ht[7], ht[8]
    inf = np.inf
    nw = cost.shape[0]
    n_act = act_out.shape[0]
    n_items = part_mask.shape[0]
    kin = act_in.shape[1]
    field = (1 << bits) - 1
    sc_present = np.empty(n_items, dtype=np.int64)
    sc_builder = np.empty(n_items, dtype=np.int64)
    sc_pmask = np.empty(n_items, dtype=np.int64)
    # states: one slot each (g, h — nan until evaluated —, closed, code, mask, parent, step)
    cap = 1024
    s_g = np.empty(cap, dtype=np.float64)
    s_h = np.empty(cap, dtype=np.float64)
    s_closed = np.zeros(cap, dtype=np.bool_)
    s_code = np.empty(cap, dtype=np.int64)
    s_mask = np.empty(cap, dtype=np.int64)
    parents = np.empty(cap, dtype=np.int64)  # per slot: the parent's slot
    rows = np.empty((cap, nw), dtype=np.int64)  # per slot: the step that reached it
    keys = np.full(2 * cap, _EMPTY, dtype=np.int64)
    vals = np.empty(2 * cap, dtype=np.int64)
    hf, hg = np.empty(4096), np.empty(4096)  # the heap's rows: f, g, tie, slot
    htie, hs = np.empty(4096, dtype=np.int64), np.empty(4096, dtype=np.int64)

    h0 = 0.0
    if use_h:
        h0 = state_bound(
            ht, start_code, start_mask, bits, track, part_mask, sc_present, sc_builder, sc_pmask, ht[24]
        )
    # how much of h a slot knows: 0 nothing, 1 the cheap terms, 2 the pairing bound with one last
    # step (4b), 3 all (the same without pairing or without a second last step)
    m_mask, scale = ht[15], ht[4]
    # the bound's tables and scratch, taken out of ht once (in the loop below, reading an array
    # out of a tuple costs reference counting per evaluation)
    n_eff, root_lb, nec_out_mask, nec_lb = ht[2], ht[3], ht[9], ht[10]
    t_a, t_aw, t_b, t_bw = ht[11], ht[12], ht[13], ht[14]
    m_w, nec_low, m_low, owner, wi, wf = ht[16], ht[17], ht[18], ht[19], ht[20], ht[21]
    nwb = nw if hand_over > 0.0 else 0  # no hand-over cost: B and BW are moot (A ≤ B)
    per = int(n_eff)
    staged = use_h and m_mask.shape[0] > 0
    # the last-step bound: the goal's action, every necessary action's necessary children,
    # whether two last steps can differ from one (``deep``), scratch for its cases
    m_root, m_child = ht[22], ht[23]
    n_ch = m_child.shape[1]
    deep = staged and m_root >= 0 and ht[24] > 1
    r1 = np.empty(n_ch + 1, dtype=np.int64)
    r2 = np.empty(3 * n_ch + 1, dtype=np.int64)
    n_case_max = (n_ch * (n_ch + 1) // 2 + 1) * ((3 * n_ch) * (3 * n_ch + 1) // 2 + 1)
    case_x = np.empty((n_case_max, 4), dtype=np.int64)
    case_s = np.empty(n_case_max)
    case_lb = np.empty(n_case_max)
    ex_mark = np.zeros(max(m_mask.shape[0], 1), dtype=np.int64)
    p0_total = 0.0  # pass 0's value for scratch_slot
    mstamp = 0  # ex_mark's stamp: one per case pass
    # the pairing bound's solutions of expanded states (pool rows), to warm-start their successors'
    n_m = m_mask.shape[0]
    pool_u = np.empty((64 if staged else 1, max(n_m, 1)))
    pool_v = np.empty((64 if staged else 1, max(n_m, 1)))
    pool_p = np.empty((64 if staged else 1, max(n_m, 1)), dtype=np.int64)
    pool_of = np.full(cap, -1, dtype=np.int64)
    n_pool = 0
    o_u = np.empty(max(n_m, 1))
    o_v = np.empty(max(n_m, 1))
    o_p = np.empty(max(n_m, 1), dtype=np.int64)
    scratch_slot = -1
    s_stage = np.zeros(cap, dtype=np.int8)
    s_stage[0] = 3
    s_g[0], s_h[0], s_code[0], s_mask[0], parents[0] = 0.0, h0, start_code, start_mask, -1
    c0 = _cell(keys, start_code)
    keys[c0], vals[c0] = start_code, 0
    n_slots = 1
    n_heap = _push(hf, hg, htie, hs, 0, h0, 0.0, 0, 0)
    tie = 1
    expanded = 0
    generated = 0
    goal_slot = -1
    status = np.zeros(1, dtype=np.int64)
    app = np.empty(n_act, dtype=np.int64)
    opt_c = np.empty((n_act, nw), dtype=np.float64)
    st_k = np.empty(nw + 1, dtype=np.int64)
    st_w = np.empty(nw + 1, dtype=np.int64)
    u_in = np.zeros(nw + 1, dtype=np.int64)
    u_field = np.zeros(nw + 1, dtype=np.int64)
    u_ag = np.zeros(nw + 1, dtype=np.int64)
    a_code = np.zeros(nw + 1, dtype=np.int64)
    a_mask = np.zeros(nw + 1, dtype=np.int64)
    c_max = np.zeros(nw + 1, dtype=np.float64)
    goal_bit = np.int64(1) << goal
    all_ag = (np.int64(1) << nw) - 1
    # one expansion's successors; where builders do not matter, steps that differ only in who does
    # what lead to the same state, and only the cheapest is kept (a table stamped per expansion)
    dedupe = not track
    b_code = np.empty(256, dtype=np.int64)
    b_mask = np.empty(256, dtype=np.int64)
    b_cost = np.empty(256)
    b_rows = np.empty((256, nw), dtype=np.int64)
    l_key, l_stamp, l_idx = _local_table(b_code, 0, -1)
    # The loop is two nested loops so that no array is ever re-bound inside the hot one: numba
    # keeps a reference count per array variable, and an array re-bound anywhere in a loop (when
    # it grows) costs two atomic updates per iteration of that loop, for every such array (that
    # was about half of the search's time). The inner loop pops, evaluates and expands states;
    # when something is too small it stops (before changing anything it cannot redo) and the
    # outer loop grows it: the step buffer and its local table when an expansion's steps do not
    # fit (the expansion is then done again: ``resume``), the slots, hash table and heap when
    # an expansion's new states might not fit, the pool before a state is popped.
    resume = -1  # a popped (closed) state whose expansion is to be done again after growing
    need = 0  # rows the aborted expansion needed
    grow_buf = False
    stamp = 0  # the local table's stamp: one per enumeration of a state's steps
    done = False
    while not done:
        if grow_buf:
            n2 = 2 * b_code.shape[0]
            b_code, b_mask, b_cost = np.empty(n2, dtype=np.int64), np.empty(n2, dtype=np.int64), np.empty(n2)
            b_rows = np.empty((n2, nw), dtype=np.int64)
            l_key, l_stamp, l_idx = _local_table(b_code, 0, -1)
            grow_buf = False
        if n_slots + need > s_g.shape[0]:
            cap = s_g.shape[0]
            while cap < n_slots + need:
                cap *= 2
            s_g, s_h, s_closed = _grow(s_g, cap), _grow(s_h, cap), _grow(s_closed, cap)
            s_code, s_mask, parents = _grow(s_code, cap), _grow(s_mask, cap), _grow(parents, cap)
            rows, s_stage, pool_of = _grow(rows, cap), _grow(s_stage, cap), _grow(pool_of, cap)
        while 2 * (n_slots + need) > keys.shape[0]:
            keys, vals = _rehash(keys, vals)
        if n_heap + need + 1 > hf.shape[0]:
            cap = hf.shape[0]
            while cap < n_heap + need + 1:
                cap *= 2
            hf, hg, htie, hs = _grow(hf, cap), _grow(hg, cap), _grow(htie, cap), _grow(hs, cap)
        if staged and n_pool == pool_u.shape[0]:
            pool_u, pool_v = _grow(pool_u, 2 * n_pool), _grow(pool_v, 2 * n_pool)
            pool_p = _grow(pool_p, 2 * n_pool)
        need = 0
        while True:  # the hot loop: nothing in it re-binds an array
            if resume >= 0:
                slot = resume
                resume = -1
            else:
                if n_heap == 0:
                    done = True
                    break
                if staged and n_pool == pool_u.shape[0]:
                    break  # the pool must have a row for the next expanded state: grow it first
                key, g_push, slot = hf[0], hg[0], hs[0]
                n_heap = _pop(hf, hg, htie, hs, n_heap)
                gc = s_g[slot]
                if s_closed[slot] or g_push > gc:
                    continue
                code, mask = s_code[slot], s_mask[slot]
                if mask & goal_bit:
                    goal_slot = slot
                    done = True
                    break
                if use_h:  # per part, the part mask of the present item holding it (_owners_into)
                    for zi in range(64):
                        owner[zi] = 0
                    for zi in range(n_items):
                        if (mask >> zi) & 1:
                            zm = part_mask[zi]
                            zb = zm
                            while zb:
                                zl = zb & -zb
                                owner[_DEBRUIJN_INDEX[((zl * _DEBRUIJN) >> 58) & 63]] = zm
                                zb ^= zl
                if s_stage[slot] < 2:  # h lazily: the cheap terms first, the pairing bound if needed
                    hv = 0.0
                    if use_h:
                        if s_stage[slot] == 1:
                            hv = s_h[slot]
                        else:  # critical_path_bound's cheap terms, written out (see above)
                            for zi in range(n_items):
                                t_a[zi] = inf
                                t_aw[zi] = inf
                                for zw in range(nwb):
                                    t_b[zw, zi] = inf
                                    t_bw[zw, zi] = inf
                            for zi in range(n_items):
                                if (mask >> zi) & 1:
                                    t_a[zi] = 0.0
                                    t_aw[zi] = 0.0
                                    zv = (code >> (bits * zi)) & field if track else 1
                                    zbld = zv - 2 if zv >= 2 else -1
                                    for zw in range(nwb):
                                        if zbld < 0 or zbld == zw:
                                            t_b[zw, zi] = 0.0
                                            t_bw[zw, zi] = 0.0
                            for za in range(n_act):
                                zo = act_out[za]
                                zm_a = 0.0
                                zs_a = 0.0
                                for zx in range(kin):
                                    zj = act_in[za, zx]
                                    if zj < 0:
                                        break
                                    if t_a[zj] > zm_a:
                                        zm_a = t_a[zj]
                                    zs_a += t_aw[zj]
                                if zm_a == inf:
                                    continue
                                for zw in range(nw):
                                    zc = cost[zw, za]
                                    if zc == inf:
                                        continue
                                    zb1 = zc + hand_over + zm_a
                                    zbw1 = zc + hand_over + zs_a
                                    if nwb > 0 and not sneed[zw, za]:
                                        zm_b = 0.0
                                        zs_b = 0.0
                                        for zx in range(kin):
                                            zj = act_in[za, zx]
                                            if zj < 0:
                                                break
                                            if t_b[zw, zj] > zm_b:
                                                zm_b = t_b[zw, zj]
                                            zs_b += t_bw[zw, zj]
                                        if zc + zm_b < zb1:
                                            zb1 = zc + zm_b
                                        if zc + zs_b < zbw1:
                                            zbw1 = zc + zs_b
                                    if nwb > 0:
                                        if zb1 < t_b[zw, zo]:
                                            t_b[zw, zo] = zb1
                                        if zbw1 < t_bw[zw, zo]:
                                            t_bw[zw, zo] = zbw1
                                    if zb1 < t_a[zo]:
                                        t_a[zo] = zb1
                                    if zbw1 < t_aw[zo]:
                                        t_aw[zo] = zbw1
                            hv = t_a[goal]
                            if hv < inf:
                                zh = t_aw[goal] / n_eff
                                if zh > hv:
                                    hv = zh
                                zk = 0
                                zh = root_lb
                                for zx in range(nec_out_mask.shape[0]):
                                    zom = nec_out_mask[zx]
                                    if owner[nec_low[zx]] & zom == zom:
                                        continue
                                    if zk % per == 0:
                                        zh += nec_lb[zx]
                                    zk += 1
                                if zh > hv:
                                    hv = zh
                                hv = _round_up(hv, scale)
                        if staged and s_stage[slot] == 0:
                            s_h[slot] = hv
                            s_stage[slot] = 1
                            if gc + hv > key:  # pushed with a lower bound: back in with a better one
                                n_heap = _push(
                                    hf, hg, htie, hs, n_heap, gc + hv, gc, tie, slot
                                )  # room: one popped
                                tie += 1
                                continue
                    s_h[slot] = hv
                    pair = staged and hv < inf
                    if not pair:
                        s_stage[slot] = 3
                        if gc + hv > key:
                            n_heap = _push(
                                hf, hg, htie, hs, n_heap, gc + hv, gc, tie, slot
                            )  # room: one popped
                            tie += 1
                            continue
                    mode = 1
                elif s_stage[slot] == 2:  # the bound with one last step known; now two
                    hv = s_h[slot]
                    pair = True
                    mode = 2
                else:  # evaluated in full before; its pairing solution is needed again unless at hand
                    pair = staged and scratch_slot != slot
                    mode = 0
                repush = False
                while pair:
                    # the pairing bound (pairing_warm, written out here: a call with its arrays costs
                    # reference counting per call). Pass 0: over the remaining actions, warm-started
                    # from the best parent's solution, into o_u, o_v, o_p (kept for the successors;
                    # skipped if they hold this state's already). Then, for ``mode`` 1 or 2, the
                    # last-step bound (4b) with that many last steps before the goal's action: one
                    # pass per case, over the rest, warm-started from pass 0. Rows: wi[0] the
                    # actions in, wi[1] global → 1-based local index, wi[2] p, wi[3] way, wi[4]
                    # used, wi[5] matched; wf[0] u, wf[1] v, wf[2] minv.
                    par = parents[slot]
                    pl = pool_of[par] if par >= 0 else -1
                    n_case = 0
                    if mode > 0 and m_root >= 0:
                        zom = m_mask[m_root]
                        if owner[m_low[m_root]] & zom != zom:
                            n_r1 = 0
                            for zx in range(n_ch):
                                zc1 = m_child[m_root, zx]
                                if zc1 >= 0:
                                    zom = m_mask[zc1]
                                    if owner[m_low[zc1]] & zom != zom:
                                        r1[n_r1] = zc1
                                        n_r1 += 1
                            for zx in range(n_r1):
                                for zy in range(zx, n_r1):
                                    zc1, zc2 = r1[zx], r1[zy]
                                    if zy == zx:
                                        zs1 = m_w[zc1, zc1]
                                        zc2 = -1
                                    elif m_w[zc1, zc2] < PAIR_NEVER:
                                        zs1 = 2.0 * m_w[zc1, zc2]
                                    else:
                                        continue
                                    n_r2 = 0  # the roots once S1 = {zc1, zc2} is done
                                    if mode > 1:
                                        for zz in range(n_r1):
                                            if r1[zz] != zc1 and r1[zz] != zc2:
                                                r2[n_r2] = r1[zz]
                                                n_r2 += 1
                                        for zq in range(2):
                                            zp = zc1 if zq == 0 else zc2
                                            if zp < 0:
                                                continue
                                            for zz in range(n_ch):
                                                zk = m_child[zp, zz]
                                                if zk >= 0:
                                                    zom = m_mask[zk]
                                                    if owner[m_low[zk]] & zom != zom:
                                                        r2[n_r2] = zk
                                                        n_r2 += 1
                                    if n_r2 == 0:
                                        case_x[n_case, 0], case_x[n_case, 1] = zc1, zc2
                                        case_x[n_case, 2], case_x[n_case, 3] = -1, -1
                                        case_s[n_case] = zs1
                                        n_case += 1
                                        continue
                                    for zu in range(n_r2):
                                        for zv in range(zu, n_r2):
                                            zd1, zd2 = r2[zu], r2[zv]
                                            if zv == zu:
                                                zs2 = m_w[zd1, zd1]
                                                zd2 = -1
                                            elif m_w[zd1, zd2] < PAIR_NEVER:
                                                zs2 = 2.0 * m_w[zd1, zd2]
                                            else:
                                                continue
                                            case_x[n_case, 0], case_x[n_case, 1] = zc1, zc2
                                            case_x[n_case, 2], case_x[n_case, 3] = zd1, zd2
                                            case_s[n_case] = zs1 + zs2
                                            n_case += 1
                    hm = 0.0
                    h_case = inf
                    # pass 0 (unless o_u, o_v, o_p hold this state's solution), then the cases in
                    # the order of a lower bound from pass 0's duals (restricted to a case's actions
                    # they stay feasible, so their sum bounds its matching from below: weak
                    # duality); a case whose bound reaches the best value so far is left out (the
                    # minimum is the same, only cheaper)
                    for zt in range(1 + n_case):
                        ze = 0
                        if zt == 0:
                            if scratch_slot == slot:
                                hm = p0_total
                                continue
                        else:
                            if zt == 1:  # the cases' lower bounds from pass 0's duals
                                zd = 0.0
                                for zx in range(n_m):
                                    zom = m_mask[zx]
                                    if owner[m_low[zx]] & zom != zom:
                                        zd += o_u[zx] + o_v[zx]
                                zd -= o_u[m_root] + o_v[m_root]
                                for zx in range(n_case):
                                    zl = m_w[m_root, m_root] + case_s[zx] + zd
                                    for zz in range(4):
                                        if case_x[zx, zz] >= 0:
                                            zl -= o_u[case_x[zx, zz]] + o_v[case_x[zx, zz]]
                                    case_lb[zx] = zl
                            zlb = inf
                            for zx in range(n_case):
                                if case_lb[zx] < zlb:
                                    zlb = case_lb[zx]
                                    ze = zx + 1
                            if ze == 0 or zlb >= h_case - 1e-9 * max(1.0, abs(h_case)):
                                break
                            case_lb[ze - 1] = inf
                            mstamp += 1
                            ex_mark[m_root] = mstamp
                            for zz in range(4):
                                if case_x[ze - 1, zz] >= 0:
                                    ex_mark[case_x[ze - 1, zz]] = mstamp
                        zn = 0
                        for zx in range(n_m):
                            zom = m_mask[zx]
                            if ze == 0:
                                o_p[zx] = -1
                            wi[1, zx] = 0
                            if owner[m_low[zx]] & zom != zom and (ze == 0 or ex_mark[zx] != mstamp):
                                wi[0, zn] = zx
                                zn += 1
                                wi[1, zx] = zn
                        total = 0.0
                        if zn > 0:
                            for zj in range(zn + 1):
                                wf[0, zj] = 0.0
                                wf[1, zj] = 0.0
                                wi[2, zj] = 0
                                wi[3, zj] = 0
                                wi[5, zj] = 0
                            if ze > 0 or pl >= 0:
                                for zk in range(1, zn + 1):
                                    zx = wi[0, zk - 1]
                                    if ze == 0:
                                        wf[0, zk] = pool_u[pl, zx]
                                        wf[1, zk] = pool_v[pl, zx]
                                        zpp = pool_p[pl, zx]
                                    else:
                                        wf[0, zk] = o_u[zx]
                                        wf[1, zk] = o_v[zx]
                                        zpp = o_p[zx]
                                    if zpp >= 0 and wi[1, zpp] > 0:
                                        wi[2, zk] = wi[1, zpp]
                                        wi[5, wi[2, zk]] = 1
                            for zi in range(1, zn + 1):
                                if wi[5, zi]:
                                    continue
                                wi[2, 0] = zi
                                zj0 = 0
                                for zj in range(zn + 1):
                                    wf[2, zj] = inf
                                    wi[4, zj] = 0
                                while True:
                                    wi[4, zj0] = 1
                                    zi0 = wi[2, zj0]
                                    zdelta = inf
                                    zj1 = 0
                                    zri = wi[0, zi0 - 1]
                                    for zj in range(1, zn + 1):
                                        if not wi[4, zj]:
                                            zcur = m_w[zri, wi[0, zj - 1]] - wf[0, zi0] - wf[1, zj]
                                            if zcur < wf[2, zj]:
                                                wf[2, zj] = zcur
                                                wi[3, zj] = zj0
                                            if wf[2, zj] < zdelta:
                                                zdelta = wf[2, zj]
                                                zj1 = zj
                                    for zj in range(zn + 1):
                                        if wi[4, zj]:
                                            wf[0, wi[2, zj]] += zdelta
                                            wf[1, zj] -= zdelta
                                        else:
                                            wf[2, zj] -= zdelta
                                    zj0 = zj1
                                    if wi[2, zj0] == 0:
                                        break
                                while True:
                                    zj1 = wi[3, zj0]
                                    wi[2, zj0] = wi[2, zj1]
                                    zj0 = zj1
                                    if zj0 == 0:
                                        break
                            for zj in range(1, zn + 1):
                                zx = wi[0, zj - 1]
                                zr = wi[0, wi[2, zj] - 1]
                                total += m_w[zr, zx]
                                if ze == 0:
                                    o_u[zx] = wf[0, zj]
                                    o_v[zx] = wf[1, zj]
                                    o_p[zx] = zr
                        if ze == 0:
                            hm = total
                            p0_total = total
                            scratch_slot = slot
                        elif m_w[m_root, m_root] + case_s[ze - 1] + total < h_case:
                            h_case = m_w[m_root, m_root] + case_s[ze - 1] + total
                    if n_case > 0:
                        hm = h_case
                    if mode == 0:
                        break
                    hm = _round_up(hm, scale)
                    if hm > hv:
                        hv = hm
                    s_h[slot] = hv
                    # one last step looked at: two next, unless they cannot differ (no two levels
                    # of the goal's action's children left, or no last-step bound at all)
                    s_stage[slot] = 2 if mode == 1 and deep and n_case > 0 else 3
                    if gc + hv > key:
                        n_heap = _push(hf, hg, htie, hs, n_heap, gc + hv, gc, tie, slot)  # room: popped
                        tie += 1
                        repush = True
                        break
                    if s_stage[slot] == 3:
                        break
                    mode = 2
                if repush:
                    continue
                s_closed[slot] = True
                expanded += 1
                if max_expanded >= 0 and expanded > max_expanded:
                    status[0] = 2
                    done = True
                    break
                if staged:  # keep this state's pairing solution (in o_u, o_v, o_p) for its successors
                    pool_u[n_pool], pool_v[n_pool], pool_p[n_pool] = o_u, o_v, o_p
                    pool_of[slot] = n_pool
                    n_pool += 1
            gc, hv = s_g[slot], s_h[slot]
            code, mask = s_code[slot], s_mask[slot]
            f_here = gc + hv
            # applicable actions and their per-agent costs in this state
            n_app = 0
            for a in range(n_act):
                if mask & inmask[a] == inmask[a]:
                    app[n_app] = a
                    for w in range(nw):
                        c = cost[w, a]
                        if c < inf:
                            need_ho = sneed[w, a]
                            if track and not need_ho:
                                for x in range(kin):
                                    j = act_in[a, x]
                                    if j < 0:
                                        break
                                    v = (code >> (bits * j)) & field
                                    if v >= 2 and v - 2 != w:
                                        need_ho = True
                                        break
                            if need_ho:
                                c += hand_over
                        opt_c[n_app, w] = c
                    n_app += 1
            # every step: choices (position k in app, agent w) with k increasing, agents distinct
            n_buf = 0
            stamp += 1
            overflow = False
            d = 0
            st_k[0] = 0
            st_w[0] = -1
            while d >= 0:
                k = st_k[d]
                w = st_w[d] + 1
                found = False
                while k < n_app:
                    if inmask[app[k]] & u_in[d] == 0:
                        while w < nw:
                            if not (u_ag[d] >> w) & 1 and opt_c[k, w] < inf:
                                found = True
                                break
                            w += 1
                        if found:
                            break
                    k += 1
                    w = 0
                if not found:
                    d -= 1
                    continue
                st_k[d] = k
                st_w[d] = w
                a = app[k]
                o = act_out[a]
                c = opt_c[k, w]
                u_in[d + 1] = u_in[d] | inmask[a]
                u_field[d + 1] = u_field[d] | infield[a]
                u_ag[d + 1] = u_ag[d] | (np.int64(1) << w)
                a_code[d + 1] = a_code[d] | (np.int64(2 + w if track else 1) << (bits * o))
                a_mask[d + 1] = a_mask[d] | (np.int64(1) << o)
                c_max[d + 1] = c if c > c_max[d] else c_max[d]
                emit = True
                # dominated: an idle agent could add a needed action within the step's cost (never
                # when every agent is busy)
                if prune and u_ag[d + 1] != all_ag:
                    for k2 in range(n_app):
                        a2 = app[k2]
                        if not necessary[a2] or inmask[a2] & u_in[d + 1]:
                            continue
                        for w2 in range(nw):
                            if not (u_ag[d + 1] >> w2) & 1 and opt_c[k2, w2] <= c_max[d + 1]:
                                emit = False
                                break
                        if not emit:
                            break
                if emit:  # into this expansion's buffer, one row per distinct next state
                    code2 = (code & ~u_field[d + 1]) | a_code[d + 1]
                    c2 = c_max[d + 1]
                    x = -1
                    if dedupe:
                        cell = _cell_stamped(l_key, l_stamp, stamp, code2)
                        if l_stamp[cell] == stamp:
                            x = l_idx[cell]
                            if c2 >= b_cost[x]:
                                x = -2  # a step at least as dear to the same state: nothing to keep
                    if x == -1:  # a new row
                        if n_buf == b_code.shape[0]:
                            overflow = True
                            break
                        x = n_buf
                        n_buf += 1
                        if dedupe:
                            l_key[cell], l_stamp[cell], l_idx[cell] = code2, stamp, x
                        b_code[x] = code2
                        b_mask[x] = (mask & ~u_in[d + 1]) | a_mask[d + 1]
                    if x >= 0:
                        b_cost[x] = c2
                        for y in range(nw):
                            b_rows[x, y] = -1
                        for y in range(d + 1):
                            b_rows[x, st_w[y]] = app[st_k[y]]
                if d + 1 < nw:
                    d += 1
                    st_k[d] = k + 1
                    st_w[d] = -1
            if overflow:  # the steps do not fit the buffer: grow it, then expand this state again
                resume = slot
                grow_buf = True
                break
            if (
                n_slots + n_buf > s_g.shape[0]
                or 2 * (n_slots + n_buf) > keys.shape[0]
                or n_heap + n_buf > hf.shape[0]
            ):  # the new states might not fit: grow, then expand this state again
                resume = slot
                need = n_buf
                break
            for x in range(n_buf):
                generated += 1
                code2 = b_code[x]
                g2 = gc + b_cost[x]
                cell = _cell(keys, code2)
                if keys[cell] == code2:
                    slot2 = vals[cell]
                else:
                    slot2 = n_slots
                    n_slots += 1
                    keys[cell], vals[cell] = code2, slot2
                    s_g[slot2] = inf
                    s_h[slot2] = 0.0
                    s_stage[slot2] = 0
                    pool_of[slot2] = -1
                    s_closed[slot2] = False
                    s_code[slot2] = code2
                    s_mask[slot2] = b_mask[x]
                if g2 < s_g[slot2] and not s_closed[slot2]:
                    s_g[slot2] = g2
                    parents[slot2] = slot
                    rows[slot2] = b_rows[x]
                    f2 = g2 + s_h[slot2]  # s_h is 0 or a lower bound until evaluated in full
                    if s_stage[slot2] < 3 and f_here > f2:
                        f2 = f_here
                    n_heap = _push(hf, hg, htie, hs, n_heap, f2, g2, tie, slot2)
                    tie += 1
    if goal_slot < 0:
        if status[0] == 0:
            status[0] = 1
        return inf, h0, expanded, generated, parents[:0], rows[:0], status
    # the path, goal → start
    n_path = 0
    sl = goal_slot
    while sl != 0:
        n_path += 1
        sl = parents[sl]
    out_rows = np.empty((n_path, nw), dtype=np.int64)
    out_par = np.empty(n_path, dtype=np.int64)
    sl = goal_slot
    for x in range(n_path - 1, -1, -1):
        out_rows[x] = rows[sl]
        out_par[x] = s_code[parents[sl]]
        sl = parents[sl]
    return s_g[goal_slot], h0, expanded, generated, out_par, out_rows, status
