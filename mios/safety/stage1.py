"""Safety stage 1: limits on the command C before it reaches the controller pipeline.

Virtual walls (the set-point stays inside the workspace box), velocity walls (motion toward a
near wall is slowed to zero at the wall), velocity scaling (twist magnitude), value and rate
limits of the pose set-point (it moves at most v_max·dt per cycle and leads the EE by at most
pose_error_max), of the wrench and of the stiffness (so switching commands never jumps), joint
set-points inside the joint limits, and invalid-value detection: a non-finite command is refused
and reported, and the output holds the last valid command instead.
"""

from __future__ import annotations

import numpy as np

from mios.control import kernels
from mios.control.command import JOINT, Command
from mios.jit import entry
from mios.safety.limits import SafetyLimits
from mios.types import Percept

_ARRAYS = ("O_T_EE_d", "O_dP_EE_d", "F_d", "F_ff", "force_axes", "K_x", "q_d", "dq_d", "K_q", "q_null")


class CommandSafety:
    def __init__(
        self,
        limits: SafetyLimits,
        q_min: np.ndarray,
        q_max: np.ndarray,
        dq_max: np.ndarray,
        dt_s: float = 0.001,
    ):
        self.lim = limits
        self.dt = dt_s
        self.lo = np.array(limits.workspace_min)
        self.hi = np.array(limits.workspace_max)
        self.q_lo = q_min + limits.q_margin_rad
        self.q_hi = q_max - limits.q_margin_rad
        self.dq_step = dq_max * limits.dq_max_scale * dt_s
        self._dq_lim = self.dq_step / dt_s  # joint velocity set-point bound, rad/s
        self.out = Command()  # the filtered command (output, preallocated)
        self._rv = np.zeros(3)
        self._d3 = np.zeros(3)
        self._R3 = np.zeros((3, 3))
        K_max = [limits.K_trans_max] * 3 + [limits.K_rot_max] * 3
        K_step = [limits.K_trans_rate_max * dt_s] * 3 + [limits.K_rot_rate_max * dt_s] * 3
        F_max = [limits.F_max_N] * 3 + [limits.M_max_Nm] * 3
        F_step = [limits.F_rate_max_Nps * dt_s] * 3 + [limits.M_rate_max_Nmps * dt_s] * 3
        # the [K_x, F_d, F_ff] slice of a Command: bounds and per-cycle steps
        self._gw_hi = np.array(K_max + F_max + F_max)
        self._gw_lo = np.array([0.0] * 6 + [-f for f in F_max] * 2)
        self._gw_step = np.array(K_step + F_step + F_step)
        self.last_violation: str | None = None
        self.clamped = 0  # number of cycles in which some limit acted (diagnostics)
        # the kernel's entry point for these buffers and the Command/percept types (mios.jit)
        lim = limits
        self._k_stage1 = entry(
            kernels.stage1_command, self.out.buffer, self.out.buffer, Percept().O_T_EE, False, self._gw_lo,
            self._gw_hi, self._gw_step, self.q_lo, self.q_hi, self.dq_step, self._dq_lim, self.lo, self.hi,
            lim.v_max_mps, lim.omega_max_radps, lim.pose_error_max_m, lim.rot_error_max_rad, lim.wall_zone_m,
            self.dt, self._rv, self._R3, self._d3,
        )  # fmt: skip

    def initialize(self, p: Percept, c: Command | None = None) -> None:
        """Start from holding the current pose (and the given command's gains, if any)."""
        if c is not None:
            c.copy_into(self.out)
        self.out.hold(p)
        self.out.q_null[:] = p.q if c is None else c.q_null

    def filter(self, p: Percept, c: Command) -> str | None:
        """Write the limited version of ``c`` into ``self.out``; return a fault reason or None."""
        o, lim = self.out, self.lim
        code = self._k_stage1(
            c.buffer, o.buffer, p.O_T_EE, c.mode == JOINT, self._gw_lo, self._gw_hi, self._gw_step,
            self.q_lo, self.q_hi, self.dq_step, self._dq_lim, self.lo, self.hi, lim.v_max_mps,
            lim.omega_max_radps, lim.pose_error_max_m, lim.rot_error_max_rad, lim.wall_zone_m, self.dt,
            self._rv, self._R3, self._d3,
        )  # fmt: skip
        if code < 0:
            bad = [n for n in _ARRAYS if not np.isfinite(getattr(c, n)).all()]
            self.last_violation = f"non-finite value in command field {', '.join(bad)}"
            o.hold(p)
            return self.last_violation
        if o.mode != c.mode:
            o.mode = c.mode
        if o.gripper is not c.gripper:
            o.gripper = c.gripper
        if o.stop != c.stop:
            o.stop = c.stop
        acted = code > 0
        if acted:
            self.clamped += 1
        return None
