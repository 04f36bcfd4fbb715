"""Compiled skill-engine kernels: policy programs and condition programs (numba, cached).

A *program* is one flat float64 array of blocks ``[op, size, payload…]`` (``size`` counts the
two header slots). Each compilable policy or condition owns one block; a manipulation primitive
concatenates its policies' blocks into one program and a skill its conditions' blocks, and the
Python objects keep *views* of their block, so the state lives in one place whether a policy is
stepped alone or as part of a program. One call then runs a whole primitive (or checks all the
conditions of a skill) per cycle instead of dozens of Python method calls.

The payload layouts are the ``*_`` index constants below; :mod:`mios.skills.program` and the
policy classes write them. Command buffer ``C`` (74,) is :class:`mios.control.command.Command`'s
flat buffer: ``O_T_EE_d`` row-major at 0, ``O_dP_EE_d`` at 16, ``K_x`` 22, ``F_d`` 28, ``F_ff``
34, ``force_axes`` 40. Percept inputs: ``T`` = O_T_EE (4,4), ``F`` = O_F_ext (6,), ``tau`` =
tau_ext (7,), ``grasped`` (1.0 / 0.0), time ``t`` (s). The maths is that of the policy and
condition classes (documented there) and is tested against it.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from mios.control.kernels import accumulate_costs
from mios.core.percept import IN_F, IN_GRASPED, IN_Q, IN_T, IN_TAU, IN_TIME

nb: Any = numba
_JIT = {"cache": True, "nogil": True, "fastmath": False, "error_model": "numpy"}

# command buffer offsets (mios.control.command.ARRAY_FIELDS)
C_TW, C_FD, C_FF, C_FAX, C_QD, C_DQD = 16, 28, 34, 40, 46, 53

# ---- policy opcodes and payload layouts --------------------------------------------------------
OP_CART, OP_TWIST, OP_AXIAL, OP_SPIRAL, OP_WRENCH, OP_LWRENCH, OP_LTWIST, OP_STIFF = 1, 2, 3, 4, 5, 6, 7, 8
OP_METER, OP_JOINT = 9, 10

# CartesianMotion: t_start, duration, rotate, done, rot_written, T0 (16), u (3), k_O (3), R0 (9),
# A (9), B (9), goal (16), then two ruckig profiles (s, φ), each t_end (7), p (8), v (8), a (8), j (7)
CM_T0S, CM_DUR, CM_ROT, CM_DONE, CM_ROTW = 0, 1, 2, 3, 4
CM_T0, CM_U, CM_KO, CM_R0, CM_A, CM_B, CM_GOAL, CM_PROF = 5, 21, 24, 27, 36, 45, 54, 70
PROF_SIZE = 38
CM_SIZE = CM_PROF + 2 * PROF_SIZE

# TwistMotion / MoveUntilContact
TW_T0S, TW_TPREV, TW_PROG, TW_TRAVEL, TW_FROZEN, TW_SPEED, TW_AMAX, TW_MAXTR = 0, 1, 2, 3, 4, 5, 6, 7
TW_TWIST, TW_T0, TW_MUC, TW_DIR, TW_FC, TW_CONTACT = 8, 14, 30, 31, 34, 35
TW_SIZE = 36

# AxialFollow (insertion): t_prev, remaining, goal_u, lead, v_axial, u (3), then the lateral
# CartesianMotion's whole block (header included)
AX_TPREV, AX_REM, AX_GOALU, AX_LEAD, AX_VAX, AX_U, AX_LAT = 0, 1, 2, 3, 4, 5, 8
AX_SIZE = AX_LAT + 2 + CM_SIZE

# SpiralSearch (insertion)
SP_T0S, SP_TPREV, SP_S0, SP_FOUND, SP_OFF, SP_U, SP_E1, SP_E2 = 0, 1, 2, 3, 4, 7, 10, 13
SP_PITCH, SP_RADIUS, SP_SPEED, SP_DEPTH, SP_THALF = 16, 17, 18, 19, 20
SP_SIZE = 21

# ConstantWrench: force_controlled, wrench (6)
CW_FC, CW_W = 0, 1
CW_SIZE = 7

# LissajousWrench / LissajousTwist: t_start, flag (force_controlled / rotates), a (6), ω (6), φ (6)
LW_T0S, LW_FLAG, LW_A, LW_W, LW_PH = 0, 1, 2, 8, 14
LW_SIZE = 20

# Stiffness: K_x (6) (written at configure; nothing per cycle)
ST_SIZE = 6

# ContactPathMeter (cut): normal (3), f_min, length, previous EE position (3); writes no command
ME_N, ME_FMIN, ME_LEN, ME_PREV = 0, 3, 4, 5
ME_SIZE = 8

# JointMotion: t_start, duration, done, q_goal (7), then seven ruckig profiles (one per joint)
JM_T0S, JM_DUR, JM_DONE, JM_GOAL, JM_PROF = 0, 1, 2, 3, 10
JM_SIZE = JM_PROF + 7 * PROF_SIZE

# a primitive's program: [flags, held pose set-point (16, row-major)] then the policy blocks
PRIM_HEAD = 17
# Percept.skill_input: [time_s, gripper_grasped, O_T_EE (16), O_F_ext (6), tau_ext (7), q (7)]
X_TIME, X_GRASPED, X_T, X_F, X_TAU, X_Q = IN_TIME, IN_GRASPED, IN_T, IN_F, IN_TAU, IN_Q


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def cart_done(P: np.ndarray, b: int, t: float) -> bool:
    return P[b + CM_DONE] != 0.0 or t - P[b + CM_T0S] >= P[b + CM_DUR]


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def twist_done(P: np.ndarray, b: int) -> bool:
    reached = P[b + TW_MAXTR] > 0.0 and P[b + TW_TRAVEL] >= P[b + TW_MAXTR]
    return reached or (P[b + TW_MUC] != 0.0 and P[b + TW_CONTACT] != 0.0)


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def axial_done(P: np.ndarray, b: int, t: float) -> bool:
    return P[b + AX_REM] <= 0.0 and cart_done(P, b + AX_LAT + 2, t)


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def wrench_step(P: np.ndarray, b: int, C: np.ndarray) -> None:
    o = C_FD if P[b + CW_FC] != 0.0 else C_FF
    for i in range(6):
        w = P[b + CW_W + i]
        if w != 0.0:
            C[o + i] += w


@nb.njit(**_JIT)
def lwrench_step(P: np.ndarray, b: int, t: float, C: np.ndarray) -> None:
    tau = t - P[b + LW_T0S]
    o = C_FD if P[b + LW_FLAG] != 0.0 else C_FF
    for i in range(6):
        a = P[b + LW_A + i]
        if a > 0.0:
            C[o + i] += a * math.sin(P[b + LW_W + i] * tau + P[b + LW_PH + i])


@nb.njit(**_JIT)
def _ltwist_offset(P: np.ndarray, b: int, tau: float, i: int) -> float:
    """Set-point offset ∫w dτ = a/ω (cos φ − cos(ωτ + φ)) of axis i (0 for inactive axes)."""
    a = P[b + LW_A + i]
    if a <= 0.0:
        return 0.0
    w, ph = P[b + LW_W + i], P[b + LW_PH + i]
    return a / w * (math.cos(ph) - math.cos(w * tau + ph))


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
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


# ---- condition opcodes and payload layouts -----------------------------------------------------
CD_DEFAULT, CD_POSE, CD_GRASPED, CD_LOST, CD_TIMEOUT, CD_FORCE, CD_ROI, CD_DEPTH = 1, 2, 3, 4, 5, 6, 7, 8
CD_TURN, CD_JOINTS = 9, 10
# DefaultErrors: f_max², m_max², ROI lo (3), hi (3), t_start, t_max
DE_F2, DE_M2, DE_LO, DE_HI, DE_T0S, DE_TMAX = 0, 1, 2, 5, 8, 9
DE_SIZE = 10
# PoseReached: target rows 0..2 of (4,4) (12), tol (3), tol_rad (may be inf)
PR_TARGET, PR_TOL, PR_TOLRAD = 0, 12, 15
PR_SIZE = 16
# Timeout: t_start, duration
TO_T0S, TO_DUR = 0, 1
TO_SIZE = 2
# ForceAbove/Below: threshold, offset (0 force / 3 moment), has direction, direction (3), below,
# absolute (|component along the direction|)
FA_THR, FA_OFF, FA_HASDIR, FA_DIR, FA_BELOW, FA_ABS = 0, 1, 2, 3, 6, 7
FA_SIZE = 8
# InsideROI/OutsideROI: lo (3), hi (3), outside
RO_LO, RO_HI, RO_OUT = 0, 3, 6
RO_SIZE = 7
# DepthReached: axis (3), depth, origin (3)
DR_AXIS, DR_DEPTH, DR_ORIGIN = 0, 3, 4
DR_SIZE = 7
# JointsReached: q_goal (7), tol
JR_GOAL, JR_TOL = 0, 7
JR_SIZE = 8
# TurnReached: R_0 (9, row-major), angle, tol
TR_R0, TR_ANGLE, TR_TOL = 0, 9, 10
TR_SIZE = 11


@nb.njit(**_JIT)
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


@nb.njit(**_JIT)
def _inputs(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Views of Percept.skill_input: O_T_EE (4,4), O_F_ext (6,), tau_ext (7,), q (7,), grasped."""
    T = X[X_T : X_T + 16].reshape((4, 4))
    return T, X[X_F : X_F + 6], X[X_TAU : X_TAU + 7], X[X_Q : X_Q + 7], X[X_GRASPED]


# ---- entry points (called from Python; few arguments keep the call overhead low) -----------
@nb.njit(**_JIT)
def policy_step(P: np.ndarray, X: np.ndarray, t: float, C: np.ndarray) -> None:
    """Step the policy block(s) ``P`` at time t on the percept X into the command buffer C."""
    T, F, _, _, _ = _inputs(X)
    program_step(P, 0, T, F, t, C)


@nb.njit(**_JIT)
def policy_done(P: np.ndarray, t: float) -> bool:
    return program_done(P, 0, t)


@nb.njit(**_JIT)
def run_primitive(PP: np.ndarray, X: np.ndarray, t: float, C: np.ndarray) -> int:
    T, F, _, _, _ = _inputs(X)
    return primitive_step(PP, T, F, t, C)


@nb.njit(**_JIT)
def primitive_done(PP: np.ndarray, t: float) -> bool:
    return program_done(PP, PRIM_HEAD, t)


@nb.njit(**_JIT)
def condition_check(B: np.ndarray, X: np.ndarray, t: float) -> int:
    """``condition_value`` of the single condition block B."""
    T, F, _, q, g = _inputs(X)
    return condition_value(B, 0, T, F, q, g, t)


# a skill's condition program Q: [start of the success blocks, cost terms (6), error blocks…,
# success blocks…]
Q_SUC, Q_COSTS, Q_HEAD = 0, 1, 7


@nb.njit(**_JIT)
def _checks(
    Q: np.ndarray, T: np.ndarray, F: np.ndarray, tau: np.ndarray, q: np.ndarray, g: float, t: float
) -> int:
    accumulate_costs(Q[Q_COSTS : Q_COSTS + 6], F, tau, t)
    s0 = int(Q[Q_SUC])
    i, k = Q_HEAD, 0
    while i < s0:
        if condition_value(Q, i, T, F, q, g, t) > 0:
            return k
        i += int(Q[i + 1])
        k += 1
    n = Q.shape[0]
    while i < n:
        if condition_value(Q, i, T, F, q, g, t) == 0:
            return -1
        i += int(Q[i + 1])
    return -2


@nb.njit(**_JIT)
def skill_checks(Q: np.ndarray, X: np.ndarray, t: float) -> int:
    """One skill cycle's bookkeeping (Alg. 2): accumulate the cost terms, then check the error
    conditions (any), then the success conditions (all) of the condition program Q.
    Returns the index (0-based, in block order) of the first error condition that holds, −1 if
    none holds and not all success conditions hold, −2 if none holds and all of them hold."""
    T, F, tau, q, g = _inputs(X)
    return _checks(Q, T, F, tau, q, g, t)


@nb.njit(**_JIT)
def skill_step(Q: np.ndarray, PP: np.ndarray, X: np.ndarray, t: float, C: np.ndarray, py_ok: int) -> int:
    """A whole skill cycle in s_π when its active primitive is compiled: the checks of
    ``skill_checks``, then — if nothing ended or switched — the primitive's step. ``py_ok`` says
    whether the skill's Python success conditions (if any) hold; success needs them and all of Q's.
    Returns ≥ 0: that error condition holds; −2: the success condition holds; −3: the primitive
    is done (a transition or the terminal logic is due); −1: stepped; ≤ −10: stepped and F_d
    contradicts on axis −10 − r. On every return but −1 and ≤ −10 nothing was stepped, and a
    repeated check at the same t is idempotent (so the caller may redo the cycle generically)."""
    T, F, tau, q, g = _inputs(X)
    r = _checks(Q, T, F, tau, q, g, t)
    if r >= 0 or (r == -2 and py_ok != 0):
        return r
    if program_done(PP, PRIM_HEAD, t):
        return -3
    axis = primitive_step(PP, T, F, t, C)
    return -1 if axis < 0 else -10 - axis


ENTRY_POINTS = (
    policy_step, policy_done, run_primitive, primitive_done, condition_check, skill_checks,
    skill_step, spiral_radius_angle,
)  # fmt: skip


def warm_up(command_size: int) -> None:
    """Compile (or load from numba's disk cache) every entry point with the argument types of
    the real calls, so no skill's first cycle stalls the 1 kHz loop (a cold compile takes
    seconds, a cache load a few hundred ms). Empty programs: nothing is evaluated."""
    X = np.zeros(X_Q + 7)
    C = np.zeros(command_size)
    PP = np.zeros(PRIM_HEAD)
    Q = np.zeros(Q_HEAD)
    Q[Q_SUC] = Q_HEAD
    empty = np.zeros(0)
    policy_step(empty, X, 0.0, C)
    policy_done(empty, 0.0)
    run_primitive(PP, X, 0.0, C)
    primitive_done(PP, 0.0)
    condition_check(np.zeros(2), X, 0.0)
    skill_checks(Q, X, 0.0)
    skill_step(Q, PP, X, 0.0, C, 1)
    spiral_radius_angle(np.zeros(SP_SIZE), 0, 0.0)
