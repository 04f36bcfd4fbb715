"""A friction grasp: the hold between the Franka Hand's fingertip pads and an object can slip.

The held object is tied to the hand by a MuJoCo weld (a stiff constraint, so that the object does
not wobble in the fingers while the grasp holds). What a weld cannot do by itself is let go; this
module gives it the limit that friction at the grasp force sets, and moves the weld's set-point
when the load exceeds it, so the object slides, turns in the hand, or falls out.

Model (the grasp frame G is the TCP frame: z toward the fingertips, y the fingers' closing
direction, i.e. the pad normal; the pads are the x–z plane):

- the load is the wrench the weld applies to the object (from MuJoCo's constraint forces of the
  last step, J_objᵀ f_weld), plus the object's weight when the body compensates it as Franka's
  configured load (the compensation is a fictitious force; the real fingers would carry it),
  moved to the TCP point and expressed in G: F = (F_x, F_y, F_z), M = (M_x, M_y, M_z);
- along the pad normal y the object is held by geometry (both pads), never by friction;
- the friction limits at the grasp force F_g (each pad presses with F_g), friction μ:
  tangential force ‖(F_x, F_z)‖ ≤ 2 μ F_g; pivot about the pad normal M_y ≤ 2 μ F_g r_eff with
  r_eff = √(L_x² + L_z²)/4 (torsional friction of the contact patch L_x × L_z, exact for a line
  contact, within 8 % for a square); rotation about an axis in the pad plane would press one
  side of the patch into each pad: the pads' normal forces resist it over the patch's extent
  (F_g L_z about x, F_g L_x about z) and friction adds μ F_g w (the contacts move in opposite
  directions on the two pads, lever w/2 each; w the grasp width) — so a round peg (a line contact,
  L_x ≈ 0) spins about its own axis at μ F_g w, while a flat key bow does not turn in the hand;
- fingertips with a V-groove (scene parameter ``pad_groove_deg``; the Franka Hand's own pads are
  flat) seat a round part on two lines per pad, at ±a = r sin β from the pad's centre line, their
  normals leaning β off the pad normal: each pad's F_g becomes F_g / cos β of normal force, the
  pivot about the pad normal gets the lines' lever (`line_pivot_lever`, against L/4 for one
  central line) and the walls' wedge, and sliding sideways means climbing a wall
  (`_groove_load`); a part too big for the groove rests on the pads' edges;
- these combine in an ellipsoidal limit surface, s² = Σ (load_i / cap_i)² ≤ 1 (the standard
  approximation of a patch contact's limit surface, Goyal, Ruina & Papadopoulos 1991; Howe &
  Cutkosky 1996);
- beyond it (s > 1) the object slips along the surface's normal, the direction of the load it
  carries: v_i = −g_i (1 − 1/s) (load_i / cap_i) / s (a regularised Coulomb law: the grasp
  transmits the limit plus a small excess while slipping; the slip speed is bounded by
  g = ``SLIP_GAIN_T`` m/s, ``SLIP_GAIN_R`` rad/s);
- the contact patch is the overlap of the pad rectangle with the object's extent in the pad
  plane (from the object's geometry at the grasp), shifted by the accumulated slip: an object
  that slides out along z loses grip length and with it friction torque; when no overlap is
  left, or the object turned more than ``LOST_ANGLE_RAD`` in the hand, the object is lost.

The per-cycle part is one numba kernel on preallocated arrays (`slip_step`).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from mios.jit import JIT_OPTIONS

nb: Any = numba

_JIT = JIT_OPTIONS

#: Franka Hand fingertip pad, from the URDF's collision box at the finger tip (17.5 × 18.5 mm)
PAD_HALF_X_M = 0.00875
PAD_HALF_Z_M = 0.00925
#: width of the contact line a round object makes on the pad (rubber-like pad flattening)
LINE_CONTACT_WIDTH_M = 0.002
#: pad/object friction coefficient (elastomer fingertip on metal or plastic: 0.6–1.0; our choice)
GRASP_FRICTION = 0.8
SLIP_GAIN_T = 0.5  # m/s of slip per unit of normalised overload
SLIP_GAIN_R = 5.0  # rad/s of slip per unit of normalised overload
LOST_ANGLE_RAD = 0.6

# one float block per grasp: parameters, state, the TCP in the hand frame, scratch, and the
# constraint rows of every equality (to find the weld's rows among MuJoCo's equality rows)
(
    P_MU,
    P_FG,
    P_W,
    P_GT,
    P_GR,
    P_X0,
    P_X1,
    P_Z0,
    P_Z1,
    P_LINE,
    P_DT,
    P_WEIGHT,
    P_OBJ,
    P_HAND,
    P_EQ,
    P_TS,
    P_GA,
    P_GCOS,
    P_GTAN,
) = range(19)
P_SIZE = 19
OFF_ST = P_SIZE
# state: accumulated slip in G (x, z, m), rotation vector (3, rad), last s, lost flag, load (6)
S_DX, S_DZ, S_RX, S_RY, S_RZ, S_LOAD, S_LOST, S_FX, S_FY, S_FZ, S_MX, S_MY, S_MZ = range(13)
S_SIZE = 13
OFF_TCP = OFF_ST + S_SIZE
OFF_WORK = OFF_TCP + 3
WORK_SIZE = 33
OFF_ROWS = OFF_WORK + WORK_SIZE


def block_size(neq: int) -> int:
    return OFF_ROWS + neq


HOLD, SLIPPING, LOST = 0, 1, 2


@nb.njit(**_JIT)
def _rodrigues(rx: float, ry: float, rz: float, R: np.ndarray) -> None:
    th = math.sqrt(rx * rx + ry * ry + rz * rz)
    if th < 1e-12:
        for i in range(3):
            for j in range(3):
                R[i, j] = 1.0 if i == j else 0.0
        R[0, 1], R[0, 2], R[1, 2] = -rz, ry, -rx
        R[1, 0], R[2, 0], R[2, 1] = rz, -ry, rx
        return
    kx, ky, kz = rx / th, ry / th, rz / th
    c, s = math.cos(th), math.sin(th)
    v = 1.0 - c
    R[0, 0], R[0, 1], R[0, 2] = c + kx * kx * v, kx * ky * v - kz * s, kx * kz * v + ky * s
    R[1, 0], R[1, 1], R[1, 2] = ky * kx * v + kz * s, c + ky * ky * v, ky * kz * v - kx * s
    R[2, 0], R[2, 1], R[2, 2] = kz * kx * v - ky * s, kz * ky * v + kx * s, c + kz * kz * v


@nb.njit(**_JIT)
def _mat2quat(R: np.ndarray, q: np.ndarray) -> None:
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q[0], q[1], q[2], q[3] = (
            0.25 * s,
            (R[2, 1] - R[1, 2]) / s,
            (R[0, 2] - R[2, 0]) / s,
            (R[1, 0] - R[0, 1]) / s,
        )
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2.0
        q[0], q[1], q[2], q[3] = (
            (R[2, 1] - R[1, 2]) / s,
            0.25 * s,
            (R[0, 1] + R[1, 0]) / s,
            (R[0, 2] + R[2, 0]) / s,
        )
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2.0
        q[0], q[1], q[2], q[3] = (
            (R[0, 2] - R[2, 0]) / s,
            (R[0, 1] + R[1, 0]) / s,
            0.25 * s,
            (R[1, 2] + R[2, 1]) / s,
        )
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2.0
        q[0], q[1], q[2], q[3] = (
            (R[1, 0] - R[0, 1]) / s,
            (R[0, 2] + R[2, 0]) / s,
            (R[1, 2] + R[2, 1]) / s,
            0.25 * s,
        )


@nb.njit(**_JIT)
def _quat2mat(q: np.ndarray, R: np.ndarray) -> None:
    w, x, y, z = q[0], q[1], q[2], q[3]
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    R[0, 0], R[0, 1], R[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    R[1, 0], R[1, 1], R[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    R[2, 0], R[2, 1], R[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)


@nb.njit(**_JIT)
def weld_wrench(
    efc_type: np.ndarray,
    efc_id: np.ndarray,
    efc_J: np.ndarray,
    efc_force: np.ndarray,
    nv: int,
    eq: int,
    dof: int,
    out: np.ndarray,
) -> None:
    """out (6,) = the weld ``eq``'s generalised force on the free joint at ``dof`` (J_objᵀ f): world
    force at the body origin (3) and torque in the body's local frame (3). The exact reference
    for the cheap reading in `slip_step` (tests compare the two)."""
    for k in range(6):
        out[k] = 0.0
    for r in range(efc_type.shape[0]):
        if efc_type[r] != 0:  # mjCNSTR_EQUALITY rows are the first rows
            break
        if efc_id[r] != eq:
            continue
        f = efc_force[r]
        base = r * nv + dof
        for k in range(6):
            out[k] += efc_J[base + k] * f


@nb.njit(**_JIT)
def load_from_rows(efc_force: np.ndarray, eq_active: np.ndarray, blk: np.ndarray, out: np.ndarray) -> bool:
    """out (6,) = the weld's wrench on the object read from its six constraint rows: world force
    at the object's origin, torque in the object's frame. MuJoCo's weld rows are the position
    error (Jacobian J_body1 − J_body2 at the anchor, so the force on the object is −f) and the
    orientation error in the object's frame scaled by torquescale/2 (for the small errors of a
    stiff weld the torque on the object is −(ts/2) f_rot, exact to the error's order)."""
    eq = int(blk[P_EQ])
    r0 = 0
    for e in range(eq):
        if eq_active[e] != 0:
            r0 += int(blk[OFF_ROWS + e])
    if r0 + 6 > efc_force.shape[0]:
        return False
    ts = 0.5 * blk[P_TS]
    for k in range(3):
        out[k] = -efc_force[r0 + k]
        out[3 + k] = -ts * efc_force[r0 + 3 + k]
    return True


def groove_contact(radius_m: float, groove_rad: float) -> tuple[float, float, float]:
    """Where a round part of ``radius_m`` touches a pad with a V-groove of included angle
    ``groove_rad``: the contact lines' offset a from the pad's centre line and cos β, tan β of
    their normals' lean off the pad normal. The walls' normals lean β = (π − angle)/2; a part too
    big for the groove rests on its edges, the pad's sides at ±``PAD_HALF_X_M`` (then the normal
    is radial: sin β = a / r). (0, 1, 0) for flat pads: the grasp's flat-pad model."""
    if groove_rad >= math.pi - 1e-9 or radius_m <= 0.0:
        return 0.0, 1.0, 0.0
    beta = 0.5 * (math.pi - groove_rad)
    a = min(radius_m * math.sin(beta), PAD_HALF_X_M)
    beta = math.asin(a / radius_m)
    return a, math.cos(beta), math.tan(beta)


@nb.njit(**_JIT)
def line_pivot_lever(a: float, L: float) -> float:
    """The mean distance from the patch centre of a contact line of length ``L`` at lateral
    offset ``a``: (1/L) ∫ √(a² + z²) dz over z ∈ [−L/2, L/2] — the lever of its friction about
    the pad normal (uniform pressure). L/4 for a line through the centre (a = 0)."""
    h = 0.5 * L
    if h <= 0.0:
        return a
    if a <= 1e-12:  # a² asinh(h/a)/h → 0 (and asinh(h/a) overflows for subnormal a)
        return 0.5 * h
    return 0.5 * (math.sqrt(a * a + h * h) + (a * a / h) * math.asinh(h / a))


@nb.njit(**_JIT)
def _groove_load(
    prm: np.ndarray, lx: float, lz: float, Fx: float, Fz: float, Mx: float, My: float, Mz: float
) -> tuple[float, float, float, float, float, float]:
    """The normalised load s and the capacities (lateral x, axial z, moments about x, y, z) of a
    round part seated in V-grooved pads. Each pad's groove touches the part along two lines at
    ±a from the pad's centre line, whose normals lean β off the pad normal (a = r sin β), so each
    pad's grasp force F_g becomes F_g / cos β of normal force, shared by the two lines:

    - axial slide (z): friction, 2 μ F_g / cos β;
    - lateral slide (x): the part would have to climb a groove wall against the grasp force
      (2 F_g tan β, frictionless wedge) on top of friction 2 μ F_g / cos β;
    - pivot about the pad normal (y): the lines' friction at their mean lever
      `line_pivot_lever` (a, L) — 2 μ F_g / cos β · ρ(a, L), against L/4 for the flat pad's single
      central line — plus the walls' wedge against the part's ends moving sideways, F_g tan β L/4
      per pad;
    - spin about the part's axis (z) and tilt toward a pad (x): as for flat pads with the normal
      force F_g / cos β in the friction terms.
    """
    mu, fg, w = prm[P_MU], prm[P_FG], prm[P_W]
    fn = fg / prm[P_GCOS]  # the normal force of each pad's two lines
    wedge = fg * prm[P_GTAN]
    cap_tz = 2.0 * mu * fn + 1e-9
    cap_tx = cap_tz + 2.0 * wedge
    cap_y = 2.0 * mu * fn * line_pivot_lever(prm[P_GA], lz) + 0.5 * wedge * lz + 1e-12
    cap_x = mu * fn * w + fg * lz + 1e-12
    cap_z = mu * fn * w + fg * lx + 1e-12
    s2 = (Fx / cap_tx) ** 2 + (Fz / cap_tz) ** 2 + (My / cap_y) ** 2 + (Mx / cap_x) ** 2 + (Mz / cap_z) ** 2
    return math.sqrt(s2), cap_tx, cap_tz, cap_x, cap_y, cap_z


@nb.njit(**_JIT)
def slip_step(
    efc_force: np.ndarray,  # (nefc,) MuJoCo's constraint forces of the last step
    eq_active: np.ndarray,  # (neq,) bool
    xpos: np.ndarray,  # (nbody, 3)
    xmat: np.ndarray,  # (nbody, 9)
    eq_data: np.ndarray,  # (neq, 11): the weld's relpose is eq_data[eq, 3:10]
    blk: np.ndarray,  # the grasp's block (parameters, state, scratch)
) -> int:
    """One cycle of the friction grasp: HOLD, SLIPPING (relpose moved) or LOST."""
    prm = blk[0:P_SIZE]
    st = blk[OFF_ST : OFF_ST + S_SIZE]
    tcp_h = blk[OFF_TCP : OFF_TCP + 3]
    work = blk[OFF_WORK : OFF_WORK + WORK_SIZE]
    if st[S_LOST] != 0.0:
        return LOST
    obj, hand, eq = int(prm[P_OBJ]), int(prm[P_HAND]), int(prm[P_EQ])
    w_obj = work[27:33]
    if not load_from_rows(efc_force, eq_active, blk, w_obj):
        return HOLD
    obj_pos, obj_R, hand_pos, hand_R = xpos[obj], xmat[obj], xpos[hand], xmat[hand]
    relpose = eq_data[eq, 3:10]
    # world wrench on the object at its origin: force, torque (local → world)
    fx, fy, fz = w_obj[0], w_obj[1], w_obj[2] + prm[P_WEIGHT]
    tl0, tl1, tl2 = w_obj[3], w_obj[4], w_obj[5]
    tx = obj_R[0] * tl0 + obj_R[1] * tl1 + obj_R[2] * tl2
    ty = obj_R[3] * tl0 + obj_R[4] * tl1 + obj_R[5] * tl2
    tz = obj_R[6] * tl0 + obj_R[7] * tl1 + obj_R[8] * tl2
    # TCP point in the world, then the torque about it: τ_tcp = τ + (x_obj − x_tcp) × F
    px = hand_pos[0] + hand_R[0] * tcp_h[0] + hand_R[1] * tcp_h[1] + hand_R[2] * tcp_h[2]
    py = hand_pos[1] + hand_R[3] * tcp_h[0] + hand_R[4] * tcp_h[1] + hand_R[5] * tcp_h[2]
    pz = hand_pos[2] + hand_R[6] * tcp_h[0] + hand_R[7] * tcp_h[1] + hand_R[8] * tcp_h[2]
    rx, ry, rz = obj_pos[0] - px, obj_pos[1] - py, obj_pos[2] - pz
    tx += ry * fz - rz * fy
    ty += rz * fx - rx * fz
    tz += rx * fy - ry * fx
    # into the grasp frame (Rᵀ v)
    Fx = hand_R[0] * fx + hand_R[3] * fy + hand_R[6] * fz
    Fy = hand_R[1] * fx + hand_R[4] * fy + hand_R[7] * fz
    Fz = hand_R[2] * fx + hand_R[5] * fy + hand_R[8] * fz
    Mx = hand_R[0] * tx + hand_R[3] * ty + hand_R[6] * tz
    My = hand_R[1] * tx + hand_R[4] * ty + hand_R[7] * tz
    Mz = hand_R[2] * tx + hand_R[5] * ty + hand_R[8] * tz
    st[S_FX], st[S_FY], st[S_FZ], st[S_MX], st[S_MY], st[S_MZ] = Fx, Fy, Fz, Mx, My, Mz
    # contact patch: object extent [x0, x1] × [z0, z1] (G, at the grasp) shifted by the slip,
    # intersected with the pad
    lx = min(prm[P_X1] + st[S_DX], PAD_HALF_X_M) - max(prm[P_X0] + st[S_DX], -PAD_HALF_X_M)
    lz = min(prm[P_Z1] + st[S_DZ], PAD_HALF_Z_M) - max(prm[P_Z0] + st[S_DZ], -PAD_HALF_Z_M)
    ang = math.sqrt(st[S_RX] ** 2 + st[S_RY] ** 2 + st[S_RZ] ** 2)
    if lx <= 0.0 or lz <= 0.0 or ang > LOST_ANGLE_RAD:
        st[S_LOST] = 1.0
        return LOST
    if prm[P_LINE] > 0.0:
        lx = min(lx, prm[P_LINE])
    if prm[P_GA] > 0.0:  # a round part in V-grooved pads: two contact lines per pad
        s, cap_t, cap_tz, cap_x, cap_y, cap_z = _groove_load(prm, lx, lz, Fx, Fz, Mx, My, Mz)
    else:
        mu_fg = prm[P_MU] * prm[P_FG]
        cap_t = 2.0 * mu_fg + 1e-9
        cap_tz = cap_t
        cap_y = 2.0 * mu_fg * math.sqrt(lx * lx + lz * lz) / 4.0 + 1e-12
        cap_x = mu_fg * prm[P_W] + prm[P_FG] * lz + 1e-12
        cap_z = mu_fg * prm[P_W] + prm[P_FG] * lx + 1e-12
        ft = math.sqrt(Fx * Fx + Fz * Fz)
        s2 = (ft / cap_t) ** 2 + (My / cap_y) ** 2 + (Mx / cap_x) ** 2 + (Mz / cap_z) ** 2
        s = math.sqrt(s2)
    st[S_LOAD] = s
    if s <= 1.0:
        return HOLD
    k = (1.0 - 1.0 / s) * prm[P_DT] / s
    dx = -prm[P_GT] * k * Fx / cap_t
    dz = -prm[P_GT] * k * Fz / cap_tz
    ax = -prm[P_GR] * k * Mx / cap_x
    ay = -prm[P_GR] * k * My / cap_y
    az = -prm[P_GR] * k * Mz / cap_z
    st[S_DX] += dx
    st[S_DZ] += dz
    st[S_RX] += ax
    st[S_RY] += ay
    st[S_RZ] += az
    # new relative pose (hand frame): rotate about the TCP point by (ax, ay, az) (G axes = hand
    # axes), then translate by (dx, 0, dz)
    Rd = work[0:9].reshape((3, 3))
    Rr = work[9:18].reshape((3, 3))
    Rn = work[18:27].reshape((3, 3))
    _rodrigues(ax, ay, az, Rd)
    _quat2mat(relpose[3:7], Rr)
    vx, vy, vz = relpose[0] - tcp_h[0], relpose[1] - tcp_h[1], relpose[2] - tcp_h[2]
    relpose[0] = tcp_h[0] + Rd[0, 0] * vx + Rd[0, 1] * vy + Rd[0, 2] * vz + dx
    relpose[1] = tcp_h[1] + Rd[1, 0] * vx + Rd[1, 1] * vy + Rd[1, 2] * vz
    relpose[2] = tcp_h[2] + Rd[2, 0] * vx + Rd[2, 1] * vy + Rd[2, 2] * vz + dz
    for i in range(3):
        for j in range(3):
            Rn[i, j] = Rd[i, 0] * Rr[0, j] + Rd[i, 1] * Rr[1, j] + Rd[i, 2] * Rr[2, j]
    _mat2quat(Rn, relpose[3:7])
    return SLIPPING


def warm_up() -> None:
    """Load the kernels (numba cache) on scratch arrays of the real types."""
    blk = np.zeros(block_size(2))
    blk[P_MU], blk[P_FG], blk[P_W], blk[P_DT], blk[P_TS] = 1.0, 10.0, 0.01, 0.001, 1.0
    blk[P_X0], blk[P_X1], blk[P_Z0], blk[P_Z1] = -0.01, 0.01, -0.01, 0.01
    blk[P_OBJ], blk[P_HAND], blk[P_EQ] = 1, 0, 1
    blk[OFF_ROWS], blk[OFF_ROWS + 1] = 1, 6
    eq_data = np.zeros((2, 11))
    eq_data[1, 6] = 1.0
    xmat = np.tile(np.eye(3).ravel(), (2, 1))
    slip_step(np.zeros(7), np.ones(2, dtype=np.bool_), np.zeros((2, 3)), xmat, eq_data, blk)
    weld_wrench(
        np.zeros(1, dtype=np.int32),
        np.zeros(1, dtype=np.int32),
        np.zeros(6),
        np.zeros(1),
        6,
        0,
        0,
        np.zeros(6),
    )
