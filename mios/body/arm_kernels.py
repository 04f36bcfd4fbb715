"""Compiled kernels of the simulated body's 1 kHz path (numba, cached on disk).

The simulated body reads the arm's state, commands its torques and checks its limits once per
physics step. Each of these was a handful of NumPy slice copies (each a Python-level call of a
fraction of a µs); here each is one call on views of MuJoCo's own arrays, made once per compiled
model (:meth:`mios.body.mujoco_body.MujocoBody._compile`). Semantics are those of the code they
replace (tests compare the body's readings and commands with MuJoCo's arrays).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from mios.body.rest import below_speed
from mios.control.kernels import joint_limit_code, torque_limits
from mios.jit import JIT_OPTIONS

nb: Any = numba

_JIT = JIT_OPTIONS


@nb.njit(**_JIT)
def read_arm(
    qpos_arm: np.ndarray,
    qvel_arm: np.ndarray,
    qfrc_constraint_arm: np.ndarray,
    qfrc_applied_arm: np.ndarray,
    xfrc_tau: np.ndarray,
    add_xfrc: bool,
    braked: bool,
    tau_cmd: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    tau_J: np.ndarray,
    tau_true: np.ndarray,
) -> None:
    """q, dq, the commanded torque τ_J, and the true external torque: constraint forces (contacts,
    payload) plus applied generalised forces, plus an applied wrench's torques (``add_xfrc``);
    zero while the brakes hold (their holding torque is not an external force)."""
    for k in range(q.shape[0]):
        q[k] = qpos_arm[k]
        dq[k] = qvel_arm[k]
        tau_J[k] = tau_cmd[k]
        if braked:
            tau_true[k] = 0.0
        else:
            t = qfrc_constraint_arm[k] + qfrc_applied_arm[k]
            if add_xfrc:
                t += xfrc_tau[k]
            tau_true[k] = t


@nb.njit(**_JIT)
def command_arm(
    tau_d: np.ndarray,
    tau_prev: np.ndarray,
    rate_step: float,
    tau_max: np.ndarray,
    stopped: bool,
    tau_cmd: np.ndarray,
    ctrl_arm: np.ndarray,
) -> bool:
    """The body's limiter (``torque_limits``) into τ_cmd, remembered as the next step's previous
    command and written to MuJoCo's ``ctrl``; ``stopped`` (an error or the brakes) commands zero.
    False, with zero commanded, on a non-finite τ_d."""
    ok = True
    if not stopped:
        ok = torque_limits(tau_d, tau_prev, rate_step, tau_max, tau_cmd)
    if stopped or not ok:
        for k in range(tau_cmd.shape[0]):
            tau_cmd[k] = 0.0
    for k in range(tau_cmd.shape[0]):
        tau_prev[k] = tau_cmd[k]
        ctrl_arm[k] = tau_cmd[k]
    return ok


@nb.njit(**_JIT)
def after_step(
    check_limits: bool,
    qpos_arm: np.ndarray,
    qvel_arm: np.ndarray,
    q_lo: np.ndarray,
    q_hi: np.ndarray,
    dq_max: np.ndarray,
    qacc: np.ndarray,
    qvel: np.ndarray,
    rest_speed: float,
) -> int:
    """After a physics step: ``joint_limit_code`` (0 when ``check_limits`` is False) times 2, plus
    1 if every generalised velocity is below ``rest_speed`` (:mod:`mios.body.rest`)."""
    code = joint_limit_code(qpos_arm, qvel_arm, q_lo, q_hi, dq_max, qacc) if check_limits else 0
    return 2 * code + (1 if below_speed(qvel, rest_speed) else 0)


def warm_up() -> None:
    z = np.zeros(7)
    read_arm(z, z, z, z, z, False, False, z, z.copy(), z.copy(), z.copy(), z.copy())
    command_arm(z, z.copy(), 1.0, np.ones(7), False, z.copy(), z.copy())
    after_step(True, z, z, -np.ones(7), np.ones(7), np.ones(7), np.zeros(9), np.zeros(9), 1e-5)
