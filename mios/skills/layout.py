"""Data layout of the compiled skill engine: opcodes and payload offsets of the policy and condition
blocks, the heads of primitive and condition programs, and where Ω and the command live in the
flat buffers the kernels take (see :mod:`mios.skills.kernels`). Constants only.
"""

from __future__ import annotations

from collections.abc import Mapping

from mios.control.command import ARRAY_FIELDS, Command
from mios.jit import JIT_OPTIONS
from mios.types import IN_F, IN_Q, IN_T, IN_TAU

# compile options shared by the skill kernels (numba, cached on disk)
JIT = JIT_OPTIONS  # what the skill engine's kernel modules compile with (mios.jit)

# command buffer offsets (mios.control.command.ARRAY_FIELDS) and its size
C_TW, C_FD, C_FF, C_FAX, C_QD, C_DQD = 16, 28, 34, 40, 46, 53
C_SIZE = 74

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
# Percept.skill_input: [O_T_EE (16), O_F_ext (6), tau_ext (7), q (7)]
X_T, X_F, X_TAU, X_Q = IN_T, IN_F, IN_TAU, IN_Q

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

# a skill's condition program Q: [start of the success blocks, cost terms (6), error blocks…,
# success blocks…]
Q_SUC, Q_COSTS, Q_HEAD = 0, 1, 7


# ---- the hand-kept command offsets, checked against mios.control.command at import -------------
COMMAND_OFFSETS = {
    "O_dP_EE_d": C_TW,
    "F_d": C_FD,
    "F_ff": C_FF,
    "force_axes": C_FAX,
    "q_d": C_QD,
    "dq_d": C_DQD,
}


def command_layout() -> tuple[dict[str, int], int]:
    """Where each array field of :class:`~mios.control.command.Command` starts in its flat buffer,
    and the buffer's size (from a real Command, in ``ARRAY_FIELDS`` order)."""
    c = Command()
    offsets, i = {}, 0
    for name in ARRAY_FIELDS:
        offsets[name] = i
        i += int(getattr(c, name).size)
    return offsets, int(c.buffer.shape[0])


def check_command_offsets(expected: Mapping[str, int], size: int) -> None:
    """Raise ImportError naming every offset of ``expected`` (and the size) that the Command's
    buffer does not have: the compiled kernels would write the wrong fields."""
    actual, actual_size = command_layout()
    wrong = [
        f"{k}: layout says {v}, Command has {actual.get(k)}"
        for k, v in expected.items()
        if actual.get(k) != v
    ]
    if size != actual_size:
        wrong.append(f"size: layout says {size}, Command has {actual_size}")
    if wrong:
        raise ImportError("mios.skills.layout is out of step with mios.control.command: " + "; ".join(wrong))


check_command_offsets(COMMAND_OFFSETS, C_SIZE)
