"""Safety stage 2: limits on the joint torque τ_d, the last word before the body.

Invalid values (NaN/∞) are refused: the output becomes zero torque (the body's gravity
compensation holds) and a fault is reported. Then: joint-limit repulsion inside a zone before
each limit (a spring-damper pushing away, so a commanded approach is stopped, not run through),
value limits (the joints' torque limits) and rate limits (1000 Nm/s).
Reflexes: an external wrench or joint torque above its threshold is reported as a fault.
"""

from __future__ import annotations

import math

import numpy as np

from mios.core.percept import N_JOINTS, Percept, Vec
from mios.safety.limits import SafetyLimits


class TorqueSafety:
    def __init__(self, limits: SafetyLimits, q_min: Vec, q_max: Vec, tau_max: Vec, dt_s: float = 0.001):
        self.lim = limits
        self.q_min, self.q_max, self.tau_max = q_min.copy(), q_max.copy(), tau_max.copy()
        self.step_max = limits.tau_rate_max_Nmps * dt_s
        self.tau_reflex = np.array(limits.tau_reflex_Nm)
        self.out = np.zeros(N_JOINTS)
        self._prev = np.zeros(N_JOINTS)
        self._rep = np.zeros(N_JOINTS)

    def initialize(self, tau_now: Vec | None = None) -> None:
        self._prev[:] = 0.0 if tau_now is None else tau_now

    def filter(self, p: Percept, tau: Vec) -> str | None:
        """Write the limited torque into ``self.out``; return a fault reason or None."""
        if not np.all(np.isfinite(tau)):
            self.out[:] = 0.0
            self._prev[:] = 0.0
            return "non-finite joint torque from the controller pipeline"
        lim = self.lim
        zone = lim.joint_limit_zone_rad
        # repulsion near the limits
        d_lo = p.q - self.q_min
        d_hi = self.q_max - p.q
        self._rep[:] = 0.0
        near_lo = d_lo < zone
        near_hi = d_hi < zone
        if near_lo.any() or near_hi.any():
            self._rep += np.where(
                near_lo, lim.joint_limit_K * (zone - d_lo) - lim.joint_limit_D * np.minimum(p.dq, 0.0), 0.0
            )
            self._rep -= np.where(
                near_hi, lim.joint_limit_K * (zone - d_hi) + lim.joint_limit_D * np.maximum(p.dq, 0.0), 0.0
            )
        np.add(tau, self._rep, out=self.out)
        np.clip(self.out, -self.tau_max, self.tau_max, out=self.out)
        np.clip(self.out, self._prev - self.step_max, self._prev + self.step_max, out=self.out)
        self._prev[:] = self.out
        return None

    def reflex(self, p: Percept) -> str | None:
        """A collision/contact reflex: the external load exceeds its threshold."""
        F = p.O_F_ext
        f = math.sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2])
        if f > self.lim.F_reflex_N:
            return f"cartesian_reflex: external force {f:.1f} N exceeds {self.lim.F_reflex_N} N"
        m = math.sqrt(F[3] * F[3] + F[4] * F[4] + F[5] * F[5])
        if m > self.lim.M_reflex_Nm:
            return f"cartesian_reflex: external torque {m:.1f} Nm exceeds {self.lim.M_reflex_Nm} Nm"
        over = np.abs(p.tau_ext) > self.tau_reflex
        if over.any():
            j = int(np.argmax(np.abs(p.tau_ext) / self.tau_reflex))
            return f"joint_reflex: external torque {p.tau_ext[j]:.1f} Nm at joint {j + 1}"
        return None
