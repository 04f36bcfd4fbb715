"""Compiled condition checks (numba): ``condition_value`` evaluates one condition block. Block
layouts: :mod:`mios.skills.layout`; the definitions are those of :mod:`mios.skills.conditions`.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from mios.skills.layout import (
    CD_DEFAULT,
    CD_DEPTH,
    CD_FORCE,
    CD_GRASPED,
    CD_JOINTS,
    CD_LOST,
    CD_POSE,
    CD_ROI,
    CD_TIMEOUT,
    CD_TURN,
    DE_F2,
    DE_HI,
    DE_LO,
    DE_M2,
    DE_T0S,
    DE_TMAX,
    DR_AXIS,
    DR_DEPTH,
    DR_ORIGIN,
    FA_ABS,
    FA_BELOW,
    FA_DIR,
    FA_HASDIR,
    FA_OFF,
    FA_THR,
    JIT,
    JR_GOAL,
    JR_TOL,
    PR_TARGET,
    PR_TOL,
    PR_TOLRAD,
    RO_HI,
    RO_LO,
    RO_OUT,
    TO_DUR,
    TO_T0S,
    TR_ANGLE,
    TR_R0,
    TR_TOL,
)

nb: Any = numba


@nb.njit(**JIT)
def condition_value(
    P: np.ndarray, i: int, T: np.ndarray, F: np.ndarray, q: np.ndarray, grasped: float, t: float
) -> int:
    """Evaluate the condition block at ``i``: 0 = false, > 0 = true (DefaultErrors: 1 force,
    2 moment, 3 ROI left, 4 time-out — the first that fired, in that order)."""
    op = int(P[i])
    b = i + 2
    if op == CD_DEFAULT:
        if F[0] * F[0] + F[1] * F[1] + F[2] * F[2] > P[b + DE_F2]:
            return 1
        if F[3] * F[3] + F[4] * F[4] + F[5] * F[5] > P[b + DE_M2]:
            return 2
        for k in range(3):
            x = T[k, 3]
            if not (P[b + DE_LO + k] <= x <= P[b + DE_HI + k]):
                return 3
        return 4 if t - P[b + DE_T0S] > P[b + DE_TMAX] else 0
    if op == CD_POSE:
        g = b + PR_TARGET
        dx, dy, dz = T[0, 3] - P[g + 3], T[1, 3] - P[g + 7], T[2, 3] - P[g + 11]
        for k in range(3):
            e = P[g + k] * dx + P[g + 4 + k] * dy + P[g + 8 + k] * dz
            if abs(e) > P[b + PR_TOL + k]:
                return 0
        tol_rad = P[b + PR_TOLRAD]
        if tol_rad == math.inf:
            return 1
        tr = 0.0
        for r in range(3):
            for c in range(3):
                tr += T[r, c] * P[g + 4 * r + c]
        return 1 if math.acos(max(-1.0, min(1.0, 0.5 * (tr - 1.0)))) <= tol_rad else 0
    if op == CD_GRASPED:
        return 1 if grasped != 0.0 else 0
    if op == CD_LOST:
        return 1 if grasped == 0.0 else 0
    if op == CD_TIMEOUT:
        return 1 if t - P[b + TO_T0S] > P[b + TO_DUR] else 0
    if op == CD_FORCE:
        o = int(P[b + FA_OFF])
        fx, fy, fz = F[o], F[o + 1], F[o + 2]
        if P[b + FA_HASDIR] != 0.0:
            m = fx * P[b + FA_DIR] + fy * P[b + FA_DIR + 1] + fz * P[b + FA_DIR + 2]
            if P[b + FA_ABS] != 0.0:
                m = abs(m)
        else:
            m = math.sqrt(fx * fx + fy * fy + fz * fz)
        if P[b + FA_BELOW] != 0.0:
            return 1 if m < P[b + FA_THR] else 0
        return 1 if m > P[b + FA_THR] else 0
    if op == CD_ROI:
        inside = True
        for k in range(3):
            if not (P[b + RO_LO + k] <= T[k, 3] <= P[b + RO_HI + k]):
                inside = False
        return 1 if inside != (P[b + RO_OUT] != 0.0) else 0
    if op == CD_DEPTH:
        d = 0.0
        for k in range(3):
            d += (T[k, 3] - P[b + DR_ORIGIN + k]) * P[b + DR_AXIS + k]
        return 1 if d >= P[b + DR_DEPTH] else 0
    if op == CD_TURN:
        # Rr = R_0ᵀ R: the entries (0,0), (0,1), (1,0), (1,1)
        r00 = r01 = r10 = r11 = 0.0
        for k in range(3):
            a0, a1 = P[b + TR_R0 + 3 * k], P[b + TR_R0 + 3 * k + 1]
            r00 += a0 * T[k, 0]
            r01 += a0 * T[k, 1]
            r10 += a1 * T[k, 0]
            r11 += a1 * T[k, 1]
        turned = math.atan2(r10 - r01, r00 + r11)
        return 1 if abs(turned - P[b + TR_ANGLE]) <= P[b + TR_TOL] else 0
    if op == CD_JOINTS:
        for k in range(7):
            if abs(q[k] - P[b + JR_GOAL + k]) > P[b + JR_TOL]:
                return 0
        return 1
    return 0
