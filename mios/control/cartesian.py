"""Unified Cartesian force/impedance control (thesis eq. 2.5/2.6) with nullspace control.

    F   = K (x_d - x) + D (ẋ_d - ẋ)                      impedance, on the non-force axes
        + S [F_d + k_p (F_d - F_ext) + k_i ∫(F_d - F_ext)]   force PID along the selected axes S
        + F_ff                                            feed-forward wrench
    τ_d = J^T F + N^T (K_n (q_n - q) - D_n q̇) + C(q, q̇) q̇

Gravity is compensated by the body (as on the Franka), so g(q) does not appear. The damping
D[M, K] is critically damped per axis from the operational-space inertia Λ = (J M⁻¹ Jᵀ)⁻¹:
D_ii = 2 ζ sqrt(Λ_ii K_ii). F and F_ext are wrenches the robot applies to the environment
(base frame). Pure: it sees Ω and C and returns τ; it owns preallocated work arrays.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mios.control.command import Command
from mios.control.rotation import rotvec_error
from mios.core.percept import N_JOINTS, Percept, Vec
from mios.errors import ValidationError


class CartesianImpedance:
    def __init__(
        self,
        zeta: float = 1.0,
        k_p_force: float = 0.3,
        k_i_force: float = 8.0,
        integral_limit_N: float = 10.0,
        K_null: float = 10.0,
        dt_s: float = 0.001,
    ) -> None:
        for name, v in (
            ("zeta", zeta),
            ("k_p_force", k_p_force),
            ("k_i_force", k_i_force),
            ("K_null", K_null),
        ):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValidationError(name, f"must be finite and >= 0, got {v}")
        self.zeta, self.k_p, self.k_i, self.K_null, self.dt = zeta, k_p_force, k_i_force, K_null, dt_s
        self.integral_limit = integral_limit_N
        self.D_null = 2.0 * math.sqrt(K_null) * 0.5
        self.tau = np.zeros(N_JOINTS)  # (7,) output
        self.F = np.zeros(6)  # (6,) commanded wrench on the environment
        self.e = np.zeros(6)  # (6,) pose error [m, rad]
        self.edot = np.zeros(6)
        self.D = np.zeros(6)
        self.h_i = np.zeros(6)  # force-error integral, eq. 2.6
        self._lam_diag = np.ones(6)
        self._cycle = 0
        self._tmp6 = np.zeros(6)
        self._tmp7 = np.zeros(N_JOINTS)
        self._y6 = np.zeros(6)

    def initialize(self, p: Percept) -> None:
        self.h_i[:] = 0.0
        self._update_lambda(p)

    def _update_lambda(self, p: Percept) -> None:
        Minv_JT = np.linalg.solve(p.M, p.J.T)  # (7,6)
        Lam_inv = p.J @ Minv_JT  # (6,6)
        self._lam_diag[:] = np.diag(np.linalg.inv(Lam_inv + 1e-9 * np.eye(6)))  # diagonal of Λ

    def step(self, p: Percept, c: Command) -> Vec:
        # pose error in the base frame
        np.subtract(c.O_T_EE_d[:3, 3], p.O_T_EE[:3, 3], out=self.e[:3])
        rotvec_error(c.O_T_EE_d[:3, :3], p.O_T_EE[:3, :3], self.e[3:])
        np.subtract(c.O_dP_EE_d, p.O_dP_EE, out=self.edot)
        if self._cycle % 10 == 0:  # Λ varies slowly with q: refresh at 100 Hz
            self._update_lambda(p)
        self._cycle += 1
        # D_ii = 2 ζ sqrt(Λ_ii K_ii)
        np.multiply(self._lam_diag, c.K_x, out=self.D)
        np.sqrt(self.D, out=self.D)
        self.D *= 2.0 * self.zeta
        S = c.force_axes
        F = self.F
        # impedance on the free axes: (1 - S) K e
        np.subtract(1.0, S, out=self._tmp6)
        self._tmp6 *= c.K_x
        np.multiply(self._tmp6, self.e, out=F)
        # damping on every axis
        np.multiply(self.D, self.edot, out=self._tmp6)
        F += self._tmp6
        # force PID along S
        if S.any():
            np.subtract(c.F_d, p.O_F_ext, out=self._tmp6)  # force error
            self._tmp6 *= S
            self.h_i += self._tmp6 * self.dt
            np.clip(self.h_i, -self.integral_limit, self.integral_limit, out=self.h_i)
            F += S * c.F_d + self.k_p * self._tmp6 + self.k_i * self.h_i
        else:
            self.h_i[:] = 0.0
        F += c.F_ff
        # τ = Jᵀ F + nullspace + Coriolis
        np.dot(p.J.T, F, out=self.tau)
        self._nullspace(p, c)
        self.tau += p.c
        return self.tau

    def _nullspace(self, p: Percept, c: Command) -> None:
        """τ_null = (I - Jᵀ (J Jᵀ)⁻¹ J) τ₀ with τ₀ = K_n (q_n - q) - D_n q̇ (uses Ω's factor of J Jᵀ)."""
        if self.K_null <= 0.0:
            return
        t0 = self._tmp7
        np.subtract(c.q_null, p.q, out=t0)
        t0 *= self.K_null
        t0 -= self.D_null * p.dq
        np.dot(p.J, t0, out=self._tmp6)
        mujoco.mju_cholSolve(self._y6, p.JJt_L, self._tmp6)
        self.tau += t0
        self.tau -= p.J.T @ self._y6
