"""Safety stage 1: limits on the command C before it reaches the controller pipeline.

Virtual walls (the set-point stays inside the workspace box), velocity walls (motion toward a
near wall is slowed to zero at the wall), velocity scaling (twist magnitude), value and rate
limits of the pose set-point (it moves at most v_max·dt per cycle and leads the EE by at most
pose_error_max), of the wrench and of the stiffness (so switching commands never jumps), joint
set-points inside the joint limits, and invalid-value detection: a non-finite command is refused
and reported, and the output holds the last valid command instead.
"""

from __future__ import annotations

import math

import numpy as np

from mios.control.command import JOINT, Command
from mios.control.rotation import rotvec_error, rotvec_to_matrix
from mios.core.percept import Percept
from mios.safety.limits import SafetyLimits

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
        self.out = Command()  # the filtered command (output, preallocated)
        self._rv = np.zeros(3)
        self._K_max = np.array([limits.K_trans_max] * 3 + [limits.K_rot_max] * 3)
        self._K_step = np.array([limits.K_trans_rate_max] * 3 + [limits.K_rot_rate_max] * 3) * dt_s
        self._F_max = np.array([limits.F_max_N] * 3 + [limits.M_max_Nm] * 3)
        self._F_step = np.array([limits.F_rate_max_Nps] * 3 + [limits.M_rate_max_Nmps] * 3) * dt_s
        self.last_violation: str | None = None
        self.clamped = 0  # number of cycles in which some limit acted (diagnostics)

    def initialize(self, p: Percept, c: Command | None = None) -> None:
        """Start from holding the current pose (and the given command's gains, if any)."""
        if c is not None:
            c.copy_into(self.out)
        self.out.hold(p)
        self.out.q_null[:] = p.q if c is None else c.q_null

    def filter(self, p: Percept, c: Command) -> str | None:
        """Write the limited version of ``c`` into ``self.out``; return a fault reason or None."""
        for name in _ARRAYS:
            if not np.all(np.isfinite(getattr(c, name))):
                self.last_violation = f"non-finite value in command field {name}"
                self.out.hold(p)
                self.out.F_d[:] = 0.0
                return self.last_violation
        o, lim = self.out, self.lim
        acted = False
        o.mode = c.mode
        o.gripper = c.gripper
        o.stop = c.stop
        o.force_axes[:] = np.clip(c.force_axes, 0.0, 1.0)
        o.q_null[:] = np.clip(c.q_null, self.q_lo, self.q_hi)
        o.K_q[:] = np.clip(c.K_q, 0.0, 2000.0)
        # stiffness: value and rate limits
        acted |= self._limit(o.K_x, np.clip(c.K_x, 0.0, self._K_max), self._K_step)
        # wrenches: value and rate limits
        acted |= self._limit(o.F_d, np.clip(c.F_d, -self._F_max, self._F_max), self._F_step)
        acted |= self._limit(o.F_ff, np.clip(c.F_ff, -self._F_max, self._F_max), self._F_step)
        if c.mode == JOINT:
            target = np.clip(c.q_d, self.q_lo, self.q_hi)
            acted |= self._limit(o.q_d, target, self.dq_step)
            o.dq_d[:] = np.clip(c.dq_d, -self.dq_step / self.dt, self.dq_step / self.dt)
            o.O_T_EE_d[...] = p.O_T_EE
            o.O_dP_EE_d[:] = 0.0
        else:
            acted |= self._pose(p, c)
            acted |= self._twist(p, c)
            o.q_d[:] = p.q
        if acted:
            self.clamped += 1
        return None

    @staticmethod
    def _limit(cur: np.ndarray, target: np.ndarray, step: np.ndarray) -> bool:
        """Move ``cur`` toward ``target`` by at most ``step`` per element; True if limited."""
        d = target - cur
        limited = bool(np.any(np.abs(d) > step + 1e-12))
        np.clip(d, -step, step, out=d)
        cur += d
        return limited

    def _pose(self, p: Percept, c: Command) -> bool:
        o, lim = self.out, self.lim
        acted = False
        # translation: virtual walls, then rate, then lead over the EE
        target = np.clip(c.O_T_EE_d[:3, 3], self.lo, self.hi)
        acted |= bool(np.any(target != c.O_T_EE_d[:3, 3]))
        step = lim.v_max_mps * self.dt
        d = target - o.O_T_EE_d[:3, 3]
        n = math.sqrt(float(d @ d))
        if n > step:
            d *= step / n
            acted = True
        o.O_T_EE_d[:3, 3] += d
        lead = o.O_T_EE_d[:3, 3] - p.O_T_EE[:3, 3]
        n = math.sqrt(float(lead @ lead))
        if n > lim.pose_error_max_m:
            o.O_T_EE_d[:3, 3] = p.O_T_EE[:3, 3] + lead * (lim.pose_error_max_m / n)
            acted = True
        # orientation: rate-limit the rotation from the current set-point toward the target
        rv = rotvec_error(c.O_T_EE_d[:3, :3], o.O_T_EE_d[:3, :3], self._rv)
        ang = math.sqrt(float(rv @ rv))
        if ang > 1e-12:
            max_ang = lim.omega_max_radps * self.dt
            if ang > max_ang:
                rv *= max_ang / ang
                acted = True
            o.O_T_EE_d[:3, :3] = rotvec_to_matrix(rv) @ o.O_T_EE_d[:3, :3]
        lead_r = rotvec_error(o.O_T_EE_d[:3, :3], p.O_T_EE[:3, :3], self._rv)
        ang = math.sqrt(float(lead_r @ lead_r))
        if ang > lim.rot_error_max_rad:
            lead_r *= lim.rot_error_max_rad / ang
            o.O_T_EE_d[:3, :3] = rotvec_to_matrix(lead_r) @ p.O_T_EE[:3, :3]
            acted = True
        return acted

    def _twist(self, p: Percept, c: Command) -> bool:
        o, lim = self.out, self.lim
        o.O_dP_EE_d[:] = c.O_dP_EE_d
        v, w = o.O_dP_EE_d[:3], o.O_dP_EE_d[3:]
        acted = False
        nv, nw = math.sqrt(float(v @ v)), math.sqrt(float(w @ w))
        if nv > lim.v_max_mps:
            v *= lim.v_max_mps / nv
            acted = True
        if nw > lim.omega_max_radps:
            w *= lim.omega_max_radps / nw
            acted = True
        # velocity walls: scale the component toward a near wall by the remaining distance
        x = p.O_T_EE[:3, 3]
        z = lim.wall_zone_m
        for i in range(3):
            d_lo, d_hi = x[i] - self.lo[i], self.hi[i] - x[i]
            if v[i] < 0.0 and d_lo < z:
                v[i] *= max(0.0, d_lo / z)
                acted = True
            elif v[i] > 0.0 and d_hi < z:
                v[i] *= max(0.0, d_hi / z)
                acted = True
        return acted
