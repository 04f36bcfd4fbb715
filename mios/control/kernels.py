"""Compiled kernels for the 1 kHz path (numba, cached on disk after the first compile).

Pure maths on preallocated arrays — no allocation, no I/O, no Python objects. The classes in
:mod:`mios.control` and :mod:`mios.safety` hold the state and call these once per cycle; the
equations are documented there. Everything here is tested against the plain-numpy definitions
and, through the classes, over the real plant.
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from mios.jit import JIT_OPTIONS

nb: Any = numba  # numba's decorators are untyped for mypy

_JIT = JIT_OPTIONS


@nb.njit(**_JIT)
def rotvec_error(R_d: np.ndarray, R: np.ndarray, out: np.ndarray) -> None:
    """out (3,) = log(R_d Rᵀ) as a rotation vector in the base frame (exact for all angles)."""
    e00 = R_d[0, 0] * R[0, 0] + R_d[0, 1] * R[0, 1] + R_d[0, 2] * R[0, 2]
    e11 = R_d[1, 0] * R[1, 0] + R_d[1, 1] * R[1, 1] + R_d[1, 2] * R[1, 2]
    e22 = R_d[2, 0] * R[2, 0] + R_d[2, 1] * R[2, 1] + R_d[2, 2] * R[2, 2]
    e01 = R_d[0, 0] * R[1, 0] + R_d[0, 1] * R[1, 1] + R_d[0, 2] * R[1, 2]
    e10 = R_d[1, 0] * R[0, 0] + R_d[1, 1] * R[0, 1] + R_d[1, 2] * R[0, 2]
    e02 = R_d[0, 0] * R[2, 0] + R_d[0, 1] * R[2, 1] + R_d[0, 2] * R[2, 2]
    e20 = R_d[2, 0] * R[0, 0] + R_d[2, 1] * R[0, 1] + R_d[2, 2] * R[0, 2]
    e12 = R_d[1, 0] * R[2, 0] + R_d[1, 1] * R[2, 1] + R_d[1, 2] * R[2, 2]
    e21 = R_d[2, 0] * R[1, 0] + R_d[2, 1] * R[1, 1] + R_d[2, 2] * R[1, 2]
    c = 0.5 * (e00 + e11 + e22 - 1.0)
    c = max(-1.0, min(1.0, c))
    vx, vy, vz = e21 - e12, e02 - e20, e10 - e01
    s = 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz)
    theta = math.atan2(s, c)
    if theta < 1e-9:
        out[0], out[1], out[2] = 0.5 * vx, 0.5 * vy, 0.5 * vz
    elif math.pi - theta < 1e-4:
        ax = math.sqrt(max(0.0, (e00 + 1.0) / 2.0))
        if ax > 1e-6:
            ay = math.copysign(math.sqrt(max(0.0, (e11 + 1.0) / 2.0)), e01 + e10)
            az = math.copysign(math.sqrt(max(0.0, (e22 + 1.0) / 2.0)), e02 + e20)
        else:
            ay = math.sqrt(max(0.0, (e11 + 1.0) / 2.0))
            az = math.copysign(math.sqrt(max(0.0, (e22 + 1.0) / 2.0)), e12 + e21)
        out[0], out[1], out[2] = theta * ax, theta * ay, theta * az
    else:
        k = theta / (2.0 * s)
        out[0], out[1], out[2] = k * vx, k * vy, k * vz


@nb.njit(**_JIT)
def rotate_by_rotvec(w: np.ndarray, R: np.ndarray, out: np.ndarray) -> None:
    """out (3,3) = exp(w) R (Rodrigues), out may not alias R."""
    th = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if th < 1e-12:
        for i in range(3):
            for j in range(3):
                out[i, j] = R[i, j]
        return
    kx, ky, kz = w[0] / th, w[1] / th, w[2] / th
    s, c = math.sin(th), math.cos(th)
    v = 1.0 - c
    E00, E01, E02 = c + kx * kx * v, kx * ky * v - kz * s, kx * kz * v + ky * s
    E10, E11, E12 = ky * kx * v + kz * s, c + ky * ky * v, ky * kz * v - kx * s
    E20, E21, E22 = kz * kx * v - ky * s, kz * ky * v + kx * s, c + kz * kz * v
    for j in range(3):
        out[0, j] = E00 * R[0, j] + E01 * R[1, j] + E02 * R[2, j]
        out[1, j] = E10 * R[0, j] + E11 * R[1, j] + E12 * R[2, j]
        out[2, j] = E20 * R[0, j] + E21 * R[1, j] + E22 * R[2, j]


@nb.njit(**_JIT)
def chol6(A: np.ndarray, L: np.ndarray) -> None:
    """L (6,6, lower) with L Lᵀ = A (A symmetric positive definite)."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            L[i, j] = 0.0
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = math.sqrt(max(s, 1e-300))
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]


@nb.njit(**_JIT)
def chol_solve(L: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """x = (L Lᵀ)⁻¹ b; x may alias b."""
    n = L.shape[0]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@nb.njit(**_JIT)
def lambda_diag(
    M: np.ndarray,
    J: np.ndarray,
    reg: float,
    L_M: np.ndarray,
    W: np.ndarray,
    A: np.ndarray,
    L_A: np.ndarray,
    e: np.ndarray,
    out: np.ndarray,
) -> None:
    """out (6,) = diag(Λ) with Λ = (J M⁻¹ Jᵀ + reg·I)⁻¹, the operational-space inertia.
    Work arrays: L_M (n,n), W (6,n) = (M⁻¹ Jᵀ)ᵀ, A and L_A (6,6), e (6,)."""
    n = M.shape[0]
    chol6(M, L_M)  # M is symmetric positive definite
    for r in range(6):
        chol_solve(L_M, J[r], W[r])
    for i in range(6):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += J[i, k] * W[j, k]
            A[i, j] = s
            A[j, i] = s
        A[i, i] += reg
    chol6(A, L_A)
    for i in range(6):
        for k in range(6):
            e[k] = 0.0
        e[i] = 1.0
        chol_solve(L_A, e, e)
        out[i] = e[i]


@nb.njit(**_JIT)
def external_wrench(
    J: np.ndarray, tau_ext: np.ndarray, lam: float, L: np.ndarray, work: np.ndarray, F_out: np.ndarray
) -> None:
    """L = chol(J Jᵀ + λI); F_out = -(J Jᵀ + λI)⁻¹ J τ_ext (the wrench the robot exerts)."""
    A = work  # (6,6) scratch
    for i in range(6):
        for j in range(i + 1):
            s = 0.0
            for k in range(J.shape[1]):
                s += J[i, k] * J[j, k]
            A[i, j] = s
            A[j, i] = s
        A[i, i] += lam
    chol6(A, L)
    for i in range(6):
        s = 0.0
        for k in range(J.shape[1]):
            s += J[i, k] * tau_ext[k]
        F_out[i] = s
    chol_solve(L, F_out, F_out)
    for i in range(6):
        F_out[i] = -F_out[i]


@nb.njit(**_JIT)
def cartesian_step(
    O_T_EE: np.ndarray,
    O_T_EE_d: np.ndarray,
    dP: np.ndarray,
    dP_d: np.ndarray,
    K: np.ndarray,
    S: np.ndarray,
    F_d: np.ndarray,
    F_ext: np.ndarray,
    F_ff: np.ndarray,
    h_i: np.ndarray,
    lam_diag: np.ndarray,
    zeta: float,
    kp: float,
    ki: float,
    dt: float,
    ilim: float,
    J: np.ndarray,
    L: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    q_null: np.ndarray,
    K_null: float,
    D_null: float,
    c_vec: np.ndarray,
    e: np.ndarray,
    edot: np.ndarray,
    D: np.ndarray,
    F: np.ndarray,
    tau: np.ndarray,
    t0: np.ndarray,
    y6: np.ndarray,
) -> None:
    """Eq. 2.5/2.6 with nullspace projection; see mios.control.cartesian for the law."""
    for i in range(3):
        e[i] = O_T_EE_d[i, 3] - O_T_EE[i, 3]
    rotvec_error(O_T_EE_d[:3, :3], O_T_EE[:3, :3], e[3:])
    any_force = False
    for i in range(6):
        edot[i] = dP_d[i] - dP[i]
        D[i] = 2.0 * zeta * math.sqrt(max(0.0, lam_diag[i] * K[i]))
        F[i] = (1.0 - S[i]) * K[i] * e[i] + D[i] * edot[i]
        if S[i] != 0.0:
            any_force = True
    for i in range(6):
        if any_force:
            fe = S[i] * (F_d[i] - F_ext[i])
            h = h_i[i] + fe * dt
            h_i[i] = max(-ilim, min(ilim, h))
            F[i] += S[i] * F_d[i] + kp * fe + ki * h_i[i]
        else:
            h_i[i] = 0.0
        F[i] += F_ff[i]
    n = tau.shape[0]
    for k in range(n):
        s = 0.0
        for i in range(6):
            s += J[i, k] * F[i]
        tau[k] = s + c_vec[k]
    if K_null > 0.0:
        for k in range(n):
            t0[k] = K_null * (q_null[k] - q[k]) - D_null * dq[k]
        for i in range(6):
            s = 0.0
            for k in range(n):
                s += J[i, k] * t0[k]
            y6[i] = s
        chol_solve(L, y6, y6)
        for k in range(n):
            s = 0.0
            for i in range(6):
                s += J[i, k] * y6[i]
            tau[k] += t0[k] - s


# a CartesianImpedance's state buffer: [h_i, Λ diag, e, ė, D, F, y6 (6 each), τ, t0 (7 each)]
CART_H, CART_LAM, CART_E, CART_EDOT, CART_D, CART_F, CART_Y6, CART_TAU, CART_T0, CART_SIZE = (
    0,
    6,
    12,
    18,
    24,
    30,
    36,
    42,
    49,
    56,
)


@nb.njit(**_JIT)
def cartesian_cycle(
    O_T_EE: np.ndarray,
    dP: np.ndarray,
    F_ext: np.ndarray,
    J: np.ndarray,
    L: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    c_vec: np.ndarray,
    cmd: np.ndarray,
    st: np.ndarray,
    zeta: float,
    kp: float,
    ki: float,
    dt: float,
    ilim: float,
    K_null: float,
    D_null: float,
) -> None:
    """``cartesian_step`` on a Command buffer ``cmd`` and the controller's state buffer ``st``
    (the layouts above): the same law in one call with 10 array arguments instead of 24."""
    cartesian_step(
        O_T_EE, cmd[CMD_T : CMD_T + 16].reshape((4, 4)), dP, cmd[CMD_TW : CMD_TW + 6],
        cmd[CMD_GW : CMD_GW + 6], cmd[CMD_AXES : CMD_AXES + 6], cmd[CMD_F_D : CMD_F_D + 6], F_ext,
        cmd[CMD_F_FF : CMD_F_FF + 6], st[CART_H : CART_H + 6], st[CART_LAM : CART_LAM + 6], zeta, kp, ki,
        dt, ilim, J, L, q, dq, cmd[CMD_QNULL : CMD_QNULL + 7], K_null, D_null, c_vec,
        st[CART_E : CART_E + 6], st[CART_EDOT : CART_EDOT + 6], st[CART_D : CART_D + 6],
        st[CART_F : CART_F + 6], st[CART_TAU : CART_TAU + 7], st[CART_T0 : CART_T0 + 7],
        st[CART_Y6 : CART_Y6 + 6],
    )  # fmt: skip


@nb.njit(**_JIT)
def all_finite(a: np.ndarray) -> bool:
    ok = True
    for i in range(a.shape[0]):
        ok = ok and math.isfinite(a[i])
    return ok


@nb.njit(**_JIT)
def limit_toward(
    cur: np.ndarray, target: np.ndarray, lo: np.ndarray, hi: np.ndarray, step: np.ndarray
) -> bool:
    """cur moves toward clip(target, lo, hi) by at most step per element; True if any limit acted."""
    acted = False
    for i in range(cur.shape[0]):
        t = target[i]
        if t > hi[i]:
            t = hi[i]
            acted = True
        elif t < lo[i]:
            t = lo[i]
            acted = True
        d = t - cur[i]
        if d > step[i]:
            d = step[i]
            acted = True
        elif d < -step[i]:
            d = -step[i]
            acted = True
        cur[i] += d
    return acted


@nb.njit(**_JIT)
def stage1_cartesian(
    O_T_EE: np.ndarray,
    T_cmd: np.ndarray,
    T_out: np.ndarray,
    tw_cmd: np.ndarray,
    tw_out: np.ndarray,
    ws_lo: np.ndarray,
    ws_hi: np.ndarray,
    v_max: float,
    w_max: float,
    lead_max: float,
    rot_lead_max: float,
    wall_zone: float,
    dt: float,
    rv: np.ndarray,
    R_tmp: np.ndarray,
    d: np.ndarray,
) -> bool:
    """Pose set-point (virtual walls, rate, lead) and twist (scaling, velocity walls); see stage1."""
    acted = False
    # translation target inside the workspace box
    d0 = 0.0
    for i in range(3):
        t = T_cmd[i, 3]
        if t > ws_hi[i]:
            t = ws_hi[i]
            acted = True
        elif t < ws_lo[i]:
            t = ws_lo[i]
            acted = True
        d[i] = t - T_out[i, 3]
        d0 += d[i] * d[i]
    n = math.sqrt(d0)
    step = v_max * dt
    sc = 1.0
    if n > step:
        sc = step / n
        acted = True
    lead2 = 0.0
    for i in range(3):
        T_out[i, 3] += d[i] * sc
        d[i] = T_out[i, 3] - O_T_EE[i, 3]
        lead2 += d[i] * d[i]
    lead = math.sqrt(lead2)
    if lead > lead_max:
        for i in range(3):
            T_out[i, 3] = O_T_EE[i, 3] + d[i] * (lead_max / lead)
        acted = True
    # orientation: rate-limited toward the command, then at most rot_lead_max from the EE
    rotvec_error(T_cmd[:3, :3], T_out[:3, :3], rv)
    ang = math.sqrt(rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2])
    if ang > 1e-12:
        max_ang = w_max * dt
        if ang > max_ang:
            for i in range(3):
                rv[i] *= max_ang / ang
            acted = True
        rotate_by_rotvec(rv, T_out[:3, :3], R_tmp)
        T_out[:3, :3] = R_tmp
    rotvec_error(T_out[:3, :3], O_T_EE[:3, :3], rv)
    ang = math.sqrt(rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2])
    if ang > rot_lead_max:
        for i in range(3):
            rv[i] *= rot_lead_max / ang
        rotate_by_rotvec(rv, O_T_EE[:3, :3], R_tmp)
        T_out[:3, :3] = R_tmp
        acted = True
    # twist: velocity scaling and velocity walls
    nv = 0.0
    nw = 0.0
    for i in range(3):
        tw_out[i] = tw_cmd[i]
        tw_out[i + 3] = tw_cmd[i + 3]
        nv += tw_cmd[i] * tw_cmd[i]
        nw += tw_cmd[i + 3] * tw_cmd[i + 3]
    nv = math.sqrt(nv)
    nw = math.sqrt(nw)
    if nv > v_max:
        for i in range(3):
            tw_out[i] *= v_max / nv
        acted = True
    if nw > w_max:
        for i in range(3, 6):
            tw_out[i] *= w_max / nw
        acted = True
    for i in range(3):
        x = O_T_EE[i, 3]
        d_lo = x - ws_lo[i]
        d_hi = ws_hi[i] - x
        if tw_out[i] < 0.0 and d_lo < wall_zone:
            tw_out[i] *= max(0.0, d_lo / wall_zone)
            acted = True
        elif tw_out[i] > 0.0 and d_hi < wall_zone:
            tw_out[i] *= max(0.0, d_hi / wall_zone)
            acted = True
    return acted


@nb.njit(**_JIT)
def stage2_torque(
    tau: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    tau_max: np.ndarray,
    prev: np.ndarray,
    step_max: float,
    zone: float,
    K_lim: float,
    D_lim: float,
    out: np.ndarray,
) -> bool:
    """Joint-limit repulsion, value and rate limits; False (and zero output) on a non-finite τ."""
    n = tau.shape[0]
    for k in range(n):
        if not math.isfinite(tau[k]):
            for j in range(n):
                out[j] = 0.0
                prev[j] = 0.0
            return False
    for k in range(n):
        t = tau[k]
        d_lo = q[k] - q_min[k]
        d_hi = q_max[k] - q[k]
        if d_lo < zone:
            t += K_lim * (zone - d_lo) - D_lim * min(dq[k], 0.0)
        if d_hi < zone:
            t -= K_lim * (zone - d_hi) + D_lim * max(dq[k], 0.0)
        t = max(-tau_max[k], min(tau_max[k], t))
        t = max(prev[k] - step_max, min(prev[k] + step_max, t))
        out[k] = t
        prev[k] = t
    return True


@nb.njit(**_JIT)
def reflex_code(
    F_ext: np.ndarray, tau_ext: np.ndarray, F_lim: float, M_lim: float, tau_lim: np.ndarray
) -> int:
    """0: fine; 1: force over F_lim; 2: moment over M_lim; 3 + j: joint j's external torque."""
    f = math.sqrt(F_ext[0] ** 2 + F_ext[1] ** 2 + F_ext[2] ** 2)
    if f > F_lim:
        return 1
    m = math.sqrt(F_ext[3] ** 2 + F_ext[4] ** 2 + F_ext[5] ** 2)
    if m > M_lim:
        return 2
    for j in range(tau_ext.shape[0]):
        if abs(tau_ext[j]) > tau_lim[j]:
            return 3 + j
    return 0


@nb.njit(**_JIT)
def stage2_cycle(
    tau: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    tau_max: np.ndarray,
    prev: np.ndarray,
    step_max: float,
    zone: float,
    K_lim: float,
    D_lim: float,
    out: np.ndarray,
    F_ext: np.ndarray,
    tau_ext: np.ndarray,
    F_lim: float,
    M_lim: float,
    tau_lim: np.ndarray,
) -> int:
    """Stage 2 of one cycle in one call: ``stage2_torque`` then ``reflex_code``; −1 if τ was not
    finite (zero output, no reflex check), else the reflex code (0: fine)."""
    if not stage2_torque(tau, q, dq, q_min, q_max, tau_max, prev, step_max, zone, K_lim, D_lim, out):
        return -1
    return reflex_code(F_ext, tau_ext, F_lim, M_lim, tau_lim)


@nb.njit(**_JIT)
def torque_limits(
    tau_d: np.ndarray, prev: np.ndarray, rate_step: float, tau_max: np.ndarray, out: np.ndarray
) -> bool:
    """The body's own rate and value limiter (libfranka's limitRate); False on a non-finite τ."""
    n = tau_d.shape[0]
    for k in range(n):
        if not math.isfinite(tau_d[k]):
            return False
    for k in range(n):
        t = max(prev[k] - rate_step, min(prev[k] + rate_step, tau_d[k]))
        out[k] = max(-tau_max[k], min(tau_max[k], t))
    return True


@nb.njit(**_JIT)
def joint_limit_code(
    q: np.ndarray, dq: np.ndarray, q_lo: np.ndarray, q_hi: np.ndarray, dq_max: np.ndarray, qacc: np.ndarray
) -> int:
    """0: fine; 1 + j: joint j outside its position limits; 101 + j: over its velocity limit;
    -1: the simulation diverged (non-finite accelerations)."""
    for j in range(q.shape[0]):
        if q[j] < q_lo[j] or q[j] > q_hi[j]:
            return 1 + j
    for j in range(q.shape[0]):
        if abs(dq[j]) > dq_max[j]:
            return 101 + j
    for k in range(qacc.shape[0]):
        if not math.isfinite(qacc[k]):
            return -1
    return 0


@nb.njit(**_JIT)
def accumulate_costs(state: np.ndarray, F_ext: np.ndarray, tau_ext: np.ndarray, t: float) -> None:
    """Cost terms over a skill's execution; ``state`` = [t_first, t_prev, ∫‖f‖dt, max ‖f‖,
    ∫‖τ_ext‖dt, max ‖τ_ext‖] (updated in place, once per cycle)."""
    dt = t - state[1]
    state[1] = t
    f = math.sqrt(F_ext[0] * F_ext[0] + F_ext[1] * F_ext[1] + F_ext[2] * F_ext[2])
    s = 0.0
    for k in range(tau_ext.shape[0]):
        s += tau_ext[k] * tau_ext[k]
    tau = math.sqrt(s)
    if f > state[3]:
        state[3] = f
    if tau > state[5]:
        state[5] = tau
    if dt > 0.0:
        state[2] += f * dt
        state[4] += tau * dt


# offsets in a Command's flat buffer (mios.control.command.ARRAY_FIELDS; tested there)
CMD_T, CMD_TW, CMD_GW, CMD_F_D, CMD_F_FF, CMD_AXES, CMD_QD, CMD_DQD, CMD_KQ, CMD_QNULL, CMD_SIZE = (
    0,
    16,
    22,
    28,
    34,
    40,
    46,
    53,
    60,
    67,
    74,
)


@nb.njit(**_JIT)
def stage1_command(
    cmd: np.ndarray,
    out: np.ndarray,
    O_T_EE: np.ndarray,
    joint_mode: bool,
    gw_lo: np.ndarray,
    gw_hi: np.ndarray,
    gw_step: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    dq_step: np.ndarray,
    dq_lim: np.ndarray,
    ws_lo: np.ndarray,
    ws_hi: np.ndarray,
    v_max: float,
    w_max: float,
    lead_max: float,
    rot_lead_max: float,
    wall_zone: float,
    dt: float,
    rv: np.ndarray,
    R_tmp: np.ndarray,
    d: np.ndarray,
) -> int:
    """Safety stage 1 on two Command buffers (``cmd`` in, ``out`` the filtered command): −1 if
    ``cmd`` holds a non-finite value (``out`` untouched), else 1 if some limit acted, 0 if none.
    Force axes, nullspace posture and joint stiffness pass; [K_x, F_d, F_ff] are value and rate
    limited; then the joint set-point (joint mode: limits and rate, twist zero, pose = the EE's)
    or the Cartesian pose set-point and twist (``stage1_cartesian``)."""
    if not all_finite(cmd):
        return -1
    for i in range(6):
        out[CMD_AXES + i] = cmd[CMD_AXES + i]
    for i in range(7):
        out[CMD_QNULL + i] = cmd[CMD_QNULL + i]
        out[CMD_KQ + i] = cmd[CMD_KQ + i]
    acted = limit_toward(out[CMD_GW : CMD_GW + 18], cmd[CMD_GW : CMD_GW + 18], gw_lo, gw_hi, gw_step)
    if joint_mode:
        acted |= limit_toward(out[CMD_QD : CMD_QD + 7], cmd[CMD_QD : CMD_QD + 7], q_lo, q_hi, dq_step)
        for i in range(7):
            out[CMD_DQD + i] = max(-dq_lim[i], min(dq_lim[i], cmd[CMD_DQD + i]))
        for i in range(4):
            for j in range(4):
                out[CMD_T + 4 * i + j] = O_T_EE[i, j]
        for i in range(6):
            out[CMD_TW + i] = 0.0
    else:
        acted |= stage1_cartesian(
            O_T_EE, cmd[CMD_T : CMD_T + 16].reshape((4, 4)), out[CMD_T : CMD_T + 16].reshape((4, 4)),
            cmd[CMD_TW : CMD_TW + 6], out[CMD_TW : CMD_TW + 6], ws_lo, ws_hi, v_max, w_max, lead_max,
            rot_lead_max, wall_zone, dt, rv, R_tmp, d,
        )  # fmt: skip
    return 1 if acted else 0
