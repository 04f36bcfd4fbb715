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
        self._p3 = np.zeros(3)
        self._d3 = np.zeros(3)
        K_max = [limits.K_trans_max] * 3 + [limits.K_rot_max] * 3
        K_step = [limits.K_trans_rate_max * dt_s] * 3 + [limits.K_rot_rate_max * dt_s] * 3
        F_max = [limits.F_max_N] * 3 + [limits.M_max_Nm] * 3
        F_step = [limits.F_rate_max_Nps * dt_s] * 3 + [limits.M_rate_max_Nmps * dt_s] * 3
        # the [K_x, F_d, F_ff] slice of a Command: bounds and per-cycle steps
        self._gw_hi = np.array(K_max + F_max + F_max)
        self._gw_lo = np.array([0.0] * 6 + [-f for f in F_max] * 2)
        self._gw_step = np.array(K_step + F_step + F_step)
        self._gw = np.zeros(18)
        self._d18 = np.zeros(18)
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
        o = self.out
        if not c.finite():
            bad = [n for n in _ARRAYS if not np.isfinite(getattr(c, n)).all()]
            self.last_violation = f"non-finite value in command field {', '.join(bad)}"
            o.hold(p)
            return self.last_violation
        acted = False
        o.mode = c.mode
        o.gripper = c.gripper
        o.stop = c.stop
        o.force_axes[:] = c.force_axes
        o.q_null[:] = c.q_null
        o.K_q[:] = c.K_q
        # stiffness and wrenches [K_x, F_d, F_ff]: value limits, then rate limits (one slice)
        gw = self._gw
        np.minimum(c.gains_and_wrenches, self._gw_hi, out=gw)
        np.maximum(gw, self._gw_lo, out=gw)
        acted |= self._limit(o.gains_and_wrenches, gw, self._gw_step)
        if c.mode == JOINT:
            target = np.clip(c.q_d, self.q_lo, self.q_hi)
            acted |= self._limit(o.q_d, target, self.dq_step)
            o.dq_d[:] = np.clip(c.dq_d, -self.dq_step / self.dt, self.dq_step / self.dt)
            o.O_T_EE_d[...] = p.O_T_EE
            o.O_dP_EE_d[:] = 0.0
        else:
            acted |= self._pose(p, c)
            acted |= self._twist(p, c)
        if acted:
            self.clamped += 1
        return None

    def _limit(self, cur: np.ndarray, target: np.ndarray, step: np.ndarray) -> bool:
        """Move ``cur`` toward ``target`` by at most ``step`` per element; True if limited."""
        d = self._d18[: cur.size]
        np.subtract(target, cur, out=d)
        if np.abs(d).max() <= 0.0:
            return False
        limited = bool((np.abs(d) > step + 1e-12).any())
        if limited:
            np.minimum(d, step, out=d)
            np.maximum(d, -step, out=d)
        cur += d
        return limited

    def _pose(self, p: Percept, c: Command) -> bool:
        o, lim = self.out, self.lim
        acted = False
        # translation: virtual walls, then rate, then lead over the EE
        target = self._p3
        np.minimum(c.O_T_EE_d[:3, 3], self.hi, out=target)
        np.maximum(target, self.lo, out=target)
        if target[0] != c.O_T_EE_d[0, 3] or target[1] != c.O_T_EE_d[1, 3] or target[2] != c.O_T_EE_d[2, 3]:
            acted = True
        step = lim.v_max_mps * self.dt
        d = self._d3
        np.subtract(target, o.O_T_EE_d[:3, 3], out=d)
        n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        if n > step:
            d *= step / n
            acted = True
        o.O_T_EE_d[:3, 3] += d
        lead = self._d3
        np.subtract(o.O_T_EE_d[:3, 3], p.O_T_EE[:3, 3], out=lead)
        n = math.sqrt(lead[0] * lead[0] + lead[1] * lead[1] + lead[2] * lead[2])
        if n > lim.pose_error_max_m:
            o.O_T_EE_d[:3, 3] = p.O_T_EE[:3, 3] + lead * (lim.pose_error_max_m / n)
            acted = True
        # orientation: rate-limit the rotation from the current set-point toward the target
        rv = rotvec_error(c.O_T_EE_d[:3, :3], o.O_T_EE_d[:3, :3], self._rv)
        ang = math.sqrt(rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2])
        if ang > 1e-12:
            max_ang = lim.omega_max_radps * self.dt
            if ang > max_ang:
                rv *= max_ang / ang
                acted = True
            o.O_T_EE_d[:3, :3] = rotvec_to_matrix(rv) @ o.O_T_EE_d[:3, :3]
        lead_r = rotvec_error(o.O_T_EE_d[:3, :3], p.O_T_EE[:3, :3], self._rv)
        ang = math.sqrt(lead_r[0] * lead_r[0] + lead_r[1] * lead_r[1] + lead_r[2] * lead_r[2])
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
        if not (v[0] or v[1] or v[2] or w[0] or w[1] or w[2]):
            return False
        nv = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        nw = math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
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
