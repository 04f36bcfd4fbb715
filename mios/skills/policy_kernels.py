"""Compiled policy steps (numba): one function per policy opcode, and the program loops that step
a primitive's blocks in order. Block layouts: :mod:`mios.skills.layout`; the maths is that of the
policy classes, where it is documented.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from mios.skills.layout import (
    AX_GOALU,
    AX_LAT,
    AX_LEAD,
    AX_REM,
    AX_TPREV,
    AX_U,
    AX_VAX,
    C_DQD,
    C_FAX,
    C_FD,
    C_FF,
    C_QD,
    C_TW,
    CM_A,
    CM_B,
    CM_DONE,
    CM_DUR,
    CM_GOAL,
    CM_KO,
    CM_PROF,
    CM_R0,
    CM_ROT,
    CM_ROTW,
    CM_T0,
    CM_T0S,
    CM_U,
    CW_FC,
    CW_W,
    JIT,
    JM_DONE,
    JM_DUR,
    JM_GOAL,
    JM_PROF,
    JM_T0S,
    LW_A,
    LW_FLAG,
    LW_PH,
    LW_T0S,
    LW_W,
    ME_FMIN,
    ME_LEN,
    ME_N,
    ME_PREV,
    OP_AXIAL,
    OP_CART,
    OP_JOINT,
    OP_LTWIST,
    OP_LWRENCH,
    OP_METER,
    OP_SPIRAL,
    OP_TWIST,
    OP_WRENCH,
    PRIM_HEAD,
    PROF_SIZE,
    SP_DEPTH,
    SP_E1,
    SP_E2,
    SP_FOUND,
    SP_OFF,
    SP_PITCH,
    SP_S0,
    SP_SPEED,
    SP_T0S,
    SP_THALF,
    SP_TPREV,
    SP_U,
    TW_AMAX,
    TW_CONTACT,
    TW_DIR,
    TW_FC,
    TW_FROZEN,
    TW_MAXTR,
    TW_MUC,
    TW_PROG,
    TW_SPEED,
    TW_T0,
    TW_T0S,
    TW_TPREV,
    TW_TRAVEL,
    TW_TWIST,
)

nb: Any = numba


@nb.njit(**JIT)
def _profile_at(P: np.ndarray, o: int, tau: float) -> tuple[float, float]:
    """Position and velocity of a ruckig 7-phase constant-jerk profile at time tau."""
    t_prev = 0.0
    for i in range(7):
        t_end = P[o + i]
        if tau < t_end:
            dt = tau - t_prev
            v0, a0, j = P[o + 15 + i], P[o + 23 + i], P[o + 31 + i]
            return (
                P[o + 7 + i] + dt * (v0 + dt * (0.5 * a0 + dt * j / 6.0)),
                v0 + dt * (a0 + 0.5 * dt * j),
            )
        t_prev = t_end
    return P[o + 14], P[o + 22]


@nb.njit(**JIT)
def _rodrigues(rx: float, ry: float, rz: float) -> tuple[float, ...]:
    """exp([r]x) as 9 row-major entries (as mios.skills.geometry.matrix_from_rotvec)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        return (1.0, -rz, ry, rz, 1.0, -rx, -ry, rx, 1.0)
    kx, ky, kz = rx / angle, ry / angle, rz / angle
    s, c = math.sin(angle), math.cos(angle)
    v = 1.0 - c
    return (
        c + kx * kx * v, kx * ky * v - kz * s, kx * kz * v + ky * s,
        ky * kx * v + kz * s, c + ky * ky * v, ky * kz * v - kx * s,
        kz * kx * v - ky * s, kz * ky * v + kx * s, c + kz * kz * v,
    )  # fmt: skip


@nb.njit(**JIT)
def _premultiply_rotation(C: np.ndarray, R: tuple[float, ...], src: np.ndarray, so: int, row: int) -> None:
    """C's rotation block = R · S, S the 3×3 block of ``src`` at ``so`` with row stride ``row``
    (``src`` may be ``C`` itself: S is read completely before C is written)."""
    s00, s01, s02 = src[so], src[so + 1], src[so + 2]
    s10, s11, s12 = src[so + row], src[so + row + 1], src[so + row + 2]
    s20, s21, s22 = src[so + 2 * row], src[so + 2 * row + 1], src[so + 2 * row + 2]
    for i in range(3):
        r0, r1, r2 = R[3 * i], R[3 * i + 1], R[3 * i + 2]
        C[4 * i] = r0 * s00 + r1 * s10 + r2 * s20
        C[4 * i + 1] = r0 * s01 + r1 * s11 + r2 * s21
        C[4 * i + 2] = r0 * s02 + r1 * s12 + r2 * s22


@nb.njit(**JIT)
def cart_step(P: np.ndarray, b: int, t: float, C: np.ndarray) -> None:
    tau = t - P[b + CM_T0S]
    if tau >= P[b + CM_DUR]:
        for k in range(16):
            C[k] = P[b + CM_GOAL + k]
        for k in range(6):
            C[C_TW + k] = 0.0
        P[b + CM_DONE] = 1.0
        return
    s, ds = _profile_at(P, b + CM_PROF, tau)
    phi, dphi = _profile_at(P, b + CM_PROF + PROF_SIZE, tau)
    rotate = P[b + CM_ROT] != 0.0
    if not rotate and P[b + CM_ROTW] == 0.0:
        for i in range(3):
            for j in range(3):
                C[4 * i + j] = P[b + CM_T0 + 4 * i + j]
    P[b + CM_ROTW] = 0.0 if rotate else 1.0
    for i in range(3):
        C[4 * i + 3] = P[b + CM_T0 + 4 * i + 3] + s * P[b + CM_U + i]
        C[C_TW + i] = ds * P[b + CM_U + i]
        C[C_TW + 3 + i] = dphi * P[b + CM_KO + i]
    if rotate:
        sn, cs = math.sin(phi), 1.0 - math.cos(phi)
        for i in range(3):
            for j in range(3):
                k = 3 * i + j
                C[4 * i + j] = P[b + CM_R0 + k] + sn * P[b + CM_A + k] + cs * P[b + CM_B + k]


@nb.njit(**JIT)
def cart_done(P: np.ndarray, b: int, t: float) -> bool:
    return P[b + CM_DONE] != 0.0 or t - P[b + CM_T0S] >= P[b + CM_DUR]


@nb.njit(**JIT)
def twist_step(P: np.ndarray, b: int, T: np.ndarray, F: np.ndarray, t: float, C: np.ndarray) -> None:
    if P[b + TW_MUC] != 0.0:
        if P[b + TW_CONTACT] == 0.0:
            d = b + TW_DIR
            f = F[0] * P[d] + F[1] * P[d + 1] + F[2] * P[d + 2]
            if f > P[b + TW_FC]:
                P[b + TW_CONTACT] = 1.0
                P[b + TW_FROZEN] = 1.0
        if P[b + TW_TRAVEL] >= P[b + TW_MAXTR]:
            P[b + TW_FROZEN] = 1.0
    dt = t - P[b + TW_TPREV]
    P[b + TW_TPREV] = t
    speed = P[b + TW_SPEED]
    if P[b + TW_FROZEN] != 0.0:
        scale = 0.0
    elif speed <= 0.0:
        scale = 1.0
    else:
        scale = min(1.0, P[b + TW_AMAX] * (t - P[b + TW_T0S]) / speed)
    if dt > 0.0:
        P[b + TW_PROG] += scale * dt
    s = P[b + TW_PROG]
    w = b + TW_TWIST
    P[b + TW_TRAVEL] = s * math.sqrt(P[w] * P[w] + P[w + 1] * P[w + 1] + P[w + 2] * P[w + 2])
    T0 = b + TW_T0
    for i in range(3):
        C[4 * i + 3] = P[T0 + 4 * i + 3] + P[w + i] * s
    if P[w + 3] != 0.0 or P[w + 4] != 0.0 or P[w + 5] != 0.0:
        R = _rodrigues(P[w + 3] * s, P[w + 4] * s, P[w + 5] * s)
        _premultiply_rotation(C, R, P, T0, 4)
    else:
        for i in range(3):
            for j in range(3):
                C[4 * i + j] = P[T0 + 4 * i + j]
    for k in range(6):
        C[C_TW + k] = P[w + k] * scale


@nb.njit(**JIT)
def twist_done(P: np.ndarray, b: int) -> bool:
    reached = P[b + TW_MAXTR] > 0.0 and P[b + TW_TRAVEL] >= P[b + TW_MAXTR]
    return reached or (P[b + TW_MUC] != 0.0 and P[b + TW_CONTACT] != 0.0)


@nb.njit(**JIT)
def axial_step(P: np.ndarray, b: int, T: np.ndarray, t: float, C: np.ndarray) -> None:
    dt = t - P[b + AX_TPREV]
    P[b + AX_TPREV] = t
    cart_step(P, b + AX_LAT + 2, t, C)
    u = b + AX_U
    goal_u, rem = P[b + AX_GOALU], P[b + AX_REM]
    ee_u = T[0, 3] * P[u] + T[1, 3] * P[u + 1] + T[2, 3] * P[u + 2]
    target = max(0.0, min(rem, goal_u - ee_u - P[b + AX_LEAD]))
    rem = max(target, rem - P[b + AX_VAX] * max(dt, 0.0))
    P[b + AX_REM] = rem
    x, y, z = C[3], C[7], C[11]
    shift = goal_u - (x * P[u] + y * P[u + 1] + z * P[u + 2]) - rem
    C[3] = x + shift * P[u]
    C[7] = y + shift * P[u + 1]
    C[11] = z + shift * P[u + 2]


@nb.njit(**JIT)
def axial_done(P: np.ndarray, b: int, t: float) -> bool:
    return P[b + AX_REM] <= 0.0 and cart_done(P, b + AX_LAT + 2, t)


@nb.njit(**JIT)
def spiral_radius_angle(P: np.ndarray, b: int, tau: float) -> tuple[float, float]:
    """r(τ) = √(pitch·v·τ/π) out to the radius and back, θ = 2π r / pitch."""
    t_half = P[b + SP_THALF]
    if t_half <= 0.0:
        return 0.0, 0.0
    k = math.floor(tau / t_half)  # half-cycles done: out on even ones, back on odd ones
    rem = tau - k * t_half
    tau_eff = rem if k % 2 == 0 else t_half - rem
    pitch = P[b + SP_PITCH]
    r = math.sqrt(pitch * P[b + SP_SPEED] * tau_eff / math.pi)
    return r, 2.0 * math.pi * r / pitch


@nb.njit(**JIT)
def spiral_step(P: np.ndarray, b: int, T: np.ndarray, t: float, C: np.ndarray) -> None:
    dt = t - P[b + SP_TPREV]
    P[b + SP_TPREV] = t
    u, off = b + SP_U, b + SP_OFF
    if P[b + SP_FOUND] == 0.0:
        depth = T[0, 3] * P[u] + T[1, 3] * P[u + 1] + T[2, 3] * P[u + 2] - P[b + SP_S0]
        if depth >= P[b + SP_DEPTH]:
            P[b + SP_FOUND] = 1.0
            d0, d1, d2 = T[0, 3] - C[3], T[1, 3] - C[7], T[2, 3] - C[11]
            along = d0 * P[u] + d1 * P[u + 1] + d2 * P[u + 2]
            P[off] = d0 - along * P[u]
            P[off + 1] = d1 - along * P[u + 1]
            P[off + 2] = d2 - along * P[u + 2]
        else:
            r, th = spiral_radius_angle(P, b, t - P[b + SP_T0S])
            a, bb = r * math.cos(th), r * math.sin(th)
            for i in range(3):
                new = a * P[b + SP_E1 + i] + bb * P[b + SP_E2 + i]
                if dt > 0.0:
                    C[C_TW + i] += (new - P[off + i]) / dt
                P[off + i] = new
    C[3] += P[off]
    C[7] += P[off + 1]
    C[11] += P[off + 2]


@nb.njit(**JIT)
def wrench_step(P: np.ndarray, b: int, C: np.ndarray) -> None:
    o = C_FD if P[b + CW_FC] != 0.0 else C_FF
    for i in range(6):
        w = P[b + CW_W + i]
        if w != 0.0:
            C[o + i] += w


@nb.njit(**JIT)
def lwrench_step(P: np.ndarray, b: int, t: float, C: np.ndarray) -> None:
    tau = t - P[b + LW_T0S]
    o = C_FD if P[b + LW_FLAG] != 0.0 else C_FF
    for i in range(6):
        a = P[b + LW_A + i]
        if a > 0.0:
            C[o + i] += a * math.sin(P[b + LW_W + i] * tau + P[b + LW_PH + i])


@nb.njit(**JIT)
def _ltwist_offset(P: np.ndarray, b: int, tau: float, i: int) -> float:
    """Set-point offset ∫w dτ = a/ω (cos φ − cos(ωτ + φ)) of axis i (0 for inactive axes)."""
    a = P[b + LW_A + i]
    if a <= 0.0:
        return 0.0
    w, ph = P[b + LW_W + i], P[b + LW_PH + i]
    return a / w * (math.cos(ph) - math.cos(w * tau + ph))


@nb.njit(**JIT)
def ltwist_step(P: np.ndarray, b: int, t: float, C: np.ndarray) -> None:
    tau = t - P[b + LW_T0S]
    C[3] += _ltwist_offset(P, b, tau, 0)
    C[7] += _ltwist_offset(P, b, tau, 1)
    C[11] += _ltwist_offset(P, b, tau, 2)
    if P[b + LW_FLAG] != 0.0:
        rx, ry, rz = _ltwist_offset(P, b, tau, 3), _ltwist_offset(P, b, tau, 4), _ltwist_offset(P, b, tau, 5)
        _premultiply_rotation(C, _rodrigues(rx, ry, rz), C, 0, 4)
    for i in range(6):
        a = P[b + LW_A + i]
        if a > 0.0:
            C[C_TW + i] += a * math.sin(P[b + LW_W + i] * tau + P[b + LW_PH + i])


@nb.njit(**JIT)
def joint_step(P: np.ndarray, b: int, t: float, C: np.ndarray) -> None:
    """q_d, dq_d of a synchronised 7-DoF p2p motion (the goal verbatim at the end)."""
    tau = t - P[b + JM_T0S]
    if tau >= P[b + JM_DUR]:
        for i in range(7):
            C[C_QD + i] = P[b + JM_GOAL + i]
            C[C_DQD + i] = 0.0
        P[b + JM_DONE] = 1.0
        return
    for i in range(7):
        q, dq = _profile_at(P, b + JM_PROF + i * PROF_SIZE, tau)
        C[C_QD + i] = q
        C[C_DQD + i] = dq


@nb.njit(**JIT)
def meter_step(P: np.ndarray, b: int, T: np.ndarray, F: np.ndarray) -> None:
    """Adds the EE's travel ⊥ the normal while the force along it is ≥ f_min (nothing written)."""
    n = b + ME_N
    d0, d1, d2 = T[0, 3] - P[b + ME_PREV], T[1, 3] - P[b + ME_PREV + 1], T[2, 3] - P[b + ME_PREV + 2]
    for k in range(3):
        P[b + ME_PREV + k] = T[k, 3]
    if F[0] * P[n] + F[1] * P[n + 1] + F[2] * P[n + 2] >= P[b + ME_FMIN]:
        along = d0 * P[n] + d1 * P[n + 1] + d2 * P[n + 2]
        t0, t1, t2 = d0 - along * P[n], d1 - along * P[n + 1], d2 - along * P[n + 2]
        P[b + ME_LEN] += math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)


@nb.njit(**JIT)
def program_step(P: np.ndarray, i0: int, T: np.ndarray, F: np.ndarray, t: float, C: np.ndarray) -> None:
    """Step every policy block of program ``P`` from index ``i0`` on, in order."""
    i = i0
    n = P.shape[0]
    while i < n:
        op = int(P[i])
        b = i + 2
        if op == OP_CART:
            cart_step(P, b, t, C)
        elif op == OP_TWIST:
            twist_step(P, b, T, F, t, C)
        elif op == OP_AXIAL:
            axial_step(P, b, T, t, C)
        elif op == OP_SPIRAL:
            spiral_step(P, b, T, t, C)
        elif op == OP_WRENCH:
            wrench_step(P, b, C)
        elif op == OP_LWRENCH:
            lwrench_step(P, b, t, C)
        elif op == OP_LTWIST:
            ltwist_step(P, b, t, C)
        elif op == OP_METER:
            meter_step(P, b, T, F)
        elif op == OP_JOINT:
            joint_step(P, b, t, C)
        i += int(P[i + 1])


@nb.njit(**JIT)
def program_done(P: np.ndarray, i0: int, t: float) -> bool:
    """True if every policy block of ``P`` from ``i0`` on is done (policies without an end are)."""
    i = i0
    n = P.shape[0]
    while i < n:
        op = int(P[i])
        b = i + 2
        if op == OP_CART and not cart_done(P, b, t):
            return False
        if op == OP_TWIST and not twist_done(P, b):
            return False
        if op == OP_AXIAL and not axial_done(P, b, t):
            return False
        if op == OP_JOINT and not (P[b + JM_DONE] != 0.0 or t - P[b + JM_T0S] >= P[b + JM_DUR]):
            return False
        i += int(P[i + 1])
    return True


@nb.njit(**JIT)
def primitive_step(PP: np.ndarray, T: np.ndarray, F: np.ndarray, t: float, C: np.ndarray) -> int:
    """A whole manipulation primitive's cycle (Alg. 3) from its program ``PP`` = [flags, held
    pose set-point (16), blocks…]: reset the additive channels, step the policies, check F_d
    against the force axes. flags: 1 clear the wrenches, 2 restore the held pose set-point
    (offset-only primitives), 4 check F_d. Returns the contradicting axis or −1."""
    flags = int(PP[0])
    if flags & 1:
        for k in range(6):
            C[C_FF + k] = 0.0
            C[C_FD + k] = 0.0
    if flags & 2:
        for k in range(16):
            C[k] = PP[1 + k]
        for k in range(6):
            C[C_TW + k] = 0.0
    program_step(PP, PRIM_HEAD, T, F, t, C)
    if flags & 4:
        for k in range(6):
            if C[C_FD + k] != 0.0 and C[C_FAX + k] == 0.0:
                return k
    return -1
