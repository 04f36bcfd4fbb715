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

from mios.control import kernels
from mios.jit import entry
from mios.safety.limits import SafetyLimits
from mios.types import N_JOINTS, Percept, Vec


class TorqueSafety:
    def __init__(self, limits: SafetyLimits, q_min: Vec, q_max: Vec, tau_max: Vec, dt_s: float = 0.001):
        self.lim = limits
        self.q_min, self.q_max, self.tau_max = q_min.copy(), q_max.copy(), tau_max.copy()
        self.step_max = limits.tau_rate_max_Nmps * dt_s
        self.tau_reflex = np.array(limits.tau_reflex_Nm)
        self.out = np.zeros(N_JOINTS)
        self._prev = np.zeros(N_JOINTS)
        # the cycle kernel's entry point for these buffers and the percept's types (mios.jit)
        t, lim = Percept(), limits
        self._k_cycle = entry(
            kernels.stage2_cycle, self.out, t.q, t.dq, self.q_min, self.q_max, self.tau_max, self._prev,
            self.step_max, lim.joint_limit_zone_rad, lim.joint_limit_K, lim.joint_limit_D, self.out,
            t.O_F_ext, t.tau_ext, lim.F_reflex_N, lim.M_reflex_Nm, self.tau_reflex,
        )  # fmt: skip

    def initialize(self, tau_now: Vec | None = None) -> None:
        self._prev[:] = 0.0 if tau_now is None else tau_now

    def filter(self, p: Percept, tau: Vec) -> str | None:
        """Write the limited torque into ``self.out``; return a fault reason or None."""
        lim = self.lim
        ok = kernels.stage2_torque(
            tau, p.q, p.dq, self.q_min, self.q_max, self.tau_max, self._prev, self.step_max,
            lim.joint_limit_zone_rad, lim.joint_limit_K, lim.joint_limit_D, self.out,
        )  # fmt: skip
        return None if ok else "non-finite joint torque from the controller pipeline"

    def check(self, p: Percept, tau: Vec) -> str | None:
        """``filter`` then ``reflex`` (what a cycle does) in one compiled call: the first reason."""
        lim = self.lim
        code = self._k_cycle(
            tau, p.q, p.dq, self.q_min, self.q_max, self.tau_max, self._prev, self.step_max,
            lim.joint_limit_zone_rad, lim.joint_limit_K, lim.joint_limit_D, self.out,
            p.O_F_ext, p.tau_ext, lim.F_reflex_N, lim.M_reflex_Nm, self.tau_reflex,
        )  # fmt: skip
        if code == 0:
            return None
        if code < 0:
            return "non-finite joint torque from the controller pipeline"
        return self._reflex_reason(p, code)

    def reflex(self, p: Percept) -> str | None:
        """A collision/contact reflex: the external load exceeds its threshold."""
        lim = self.lim
        code = kernels.reflex_code(p.O_F_ext, p.tau_ext, lim.F_reflex_N, lim.M_reflex_Nm, self.tau_reflex)
        if code == 0:
            return None
        return self._reflex_reason(p, code)

    def _reflex_reason(self, p: Percept, code: int) -> str:
        lim = self.lim
        F = p.O_F_ext
        if code == 1:
            return f"cartesian_reflex: external force {math.hypot(*F[:3]):.1f} N exceeds {lim.F_reflex_N} N"
        if code == 2:
            return (
                f"cartesian_reflex: external torque {math.hypot(*F[3:]):.1f} Nm exceeds {lim.M_reflex_Nm} Nm"
            )
        j = code - 3
        return (
            f"joint_reflex: external torque {p.tau_ext[j]:.1f} Nm at joint {j + 1}"
            f" exceeds {self.tau_reflex[j]} Nm"
        )
