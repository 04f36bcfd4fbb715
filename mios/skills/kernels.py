"""Compiled skill engine, the entry points called from Python (numba, cached on disk).

A *program* is one flat float64 array of blocks ``[op, size, payload…]`` (``size`` counts the
two header slots). Each compilable policy or condition owns one block; a manipulation primitive
concatenates its policies' blocks into one program and a skill its conditions' blocks, and the
Python objects keep *views* of their block, so the state lives in one place whether a policy is
stepped alone or as part of a program. One call then runs a whole primitive (or checks all the
conditions of a skill) per cycle instead of dozens of Python method calls.

The payload layouts are the index constants of :mod:`mios.skills.layout`; the policy steps are
in :mod:`mios.skills.policy_kernels`, the condition checks in :mod:`mios.skills.condition_kernels`;
:mod:`mios.skills.program` and the policy and condition classes write the blocks. The command
buffer ``C`` (74,) is :class:`mios.control.command.Command`'s flat buffer: ``O_T_EE_d`` row-major
at 0, ``O_dP_EE_d`` at 16, ``K_x`` 22, ``F_d`` 28, ``F_ff`` 34, ``force_axes`` 40, ``q_d`` 46,
``dq_d`` 53. Ω comes as ``X`` = ``Percept.skill_input`` (36,): O_T_EE (16, row-major), O_F_ext
(6), tau_ext (7), q (7); ``g`` says whether the gripper holds an object (1.0 / 0.0), and the time
``t`` (s) is passed on its own (a policy may be stepped at another time than Ω's). The maths is
that of the policy and condition classes (documented there) and is tested against it.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from mios.control.kernels import accumulate_costs
from mios.jit import entry
from mios.skills.condition_kernels import condition_value
from mios.skills.layout import (
    C_SIZE,
    JIT,
    PRIM_HEAD,
    Q_COSTS,
    Q_HEAD,
    Q_SUC,
    SP_SIZE,
    X_F,
    X_Q,
    X_T,
    X_TAU,
)
from mios.skills.policy_kernels import primitive_step, program_done, program_step, spiral_radius_angle

nb: Any = numba


@nb.njit(**JIT)
def _inputs(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Views of Percept.skill_input: O_T_EE (4,4), O_F_ext (6,), tau_ext (7,), q (7,)."""
    T = X[X_T : X_T + 16].reshape((4, 4))
    return T, X[X_F : X_F + 6], X[X_TAU : X_TAU + 7], X[X_Q : X_Q + 7]


# ---- entry points (called from Python; few arguments keep the call overhead low) -----------
@nb.njit(**JIT)
def policy_step(P: np.ndarray, X: np.ndarray, t: float, C: np.ndarray) -> None:
    """Step the policy block(s) ``P`` at time t on the percept X into the command buffer C."""
    T, F, _, _ = _inputs(X)
    program_step(P, 0, T, F, t, C)


@nb.njit(**JIT)
def policy_done(P: np.ndarray, t: float) -> bool:
    return program_done(P, 0, t)


@nb.njit(**JIT)
def run_primitive(PP: np.ndarray, X: np.ndarray, t: float, C: np.ndarray) -> int:
    T, F, _, _ = _inputs(X)
    return primitive_step(PP, T, F, t, C)


@nb.njit(**JIT)
def primitive_done(PP: np.ndarray, t: float) -> bool:
    return program_done(PP, PRIM_HEAD, t)


@nb.njit(**JIT)
def condition_check(B: np.ndarray, X: np.ndarray, g: float, t: float) -> int:
    """``condition_value`` of the single condition block B."""
    T, F, _, q = _inputs(X)
    return condition_value(B, 0, T, F, q, g, t)


@nb.njit(**JIT)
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


@nb.njit(**JIT)
def skill_checks(Q: np.ndarray, X: np.ndarray, g: float, t: float) -> int:
    """One skill cycle's bookkeeping (Alg. 2): accumulate the cost terms, then check the error
    conditions (any), then the success conditions (all) of the condition program Q.
    Returns the index (0-based, in block order) of the first error condition that holds, −1 if
    none holds and not all success conditions hold, −2 if none holds and all of them hold."""
    T, F, tau, q = _inputs(X)
    return _checks(Q, T, F, tau, q, g, t)


@nb.njit(**JIT)
def skill_step(
    Q: np.ndarray, PP: np.ndarray, X: np.ndarray, g: float, t: float, C: np.ndarray, py_ok: int
) -> int:
    """A whole skill cycle in s_π when its active primitive is compiled: the checks of
    ``skill_checks``, then — if nothing ended or switched — the primitive's step. ``py_ok`` says
    whether the skill's Python success conditions (if any) hold; success needs them and all of Q's.
    Returns ≥ 0: that error condition holds; −2: the success condition holds; −3: the primitive
    is done (a transition or the terminal logic is due); −1: stepped; ≤ −10: stepped and F_d
    contradicts on axis −10 − r. On every return but −1 and ≤ −10 nothing was stepped, and a
    repeated check at the same t is idempotent (so the caller may redo the cycle generically)."""
    T, F, tau, q = _inputs(X)
    r = _checks(Q, T, F, tau, q, g, t)
    if r >= 0 or (r == -2 and py_ok != 0):
        return r
    if program_done(PP, PRIM_HEAD, t):
        return -3
    axis = primitive_step(PP, T, F, t, C)
    return -1 if axis < 0 else -10 - axis


# what a skill cycle calls: ``skill_step``'s entry point for its argument types (1-D float64
# programs, the percept's skill input, a Command buffer; mios.jit) once ``warm_up`` ran, the
# dispatcher before
SKILL_STEP: Any = skill_step


ENTRY_POINTS = (
    policy_step, policy_done, run_primitive, primitive_done, condition_check, skill_checks,
    skill_step, spiral_radius_angle,
)  # fmt: skip


def warm_up(command_size: int = C_SIZE) -> None:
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
    condition_check(np.zeros(2), X, 0.0, 0.0)
    skill_checks(Q, X, 0.0, 0.0)
    skill_step(Q, PP, X, 0.0, 0.0, C, 1)
    global SKILL_STEP
    SKILL_STEP = entry(skill_step, Q, PP, X, 0.0, 0.0, C, 1)
    spiral_radius_angle(np.zeros(SP_SIZE), 0, 0.0)
