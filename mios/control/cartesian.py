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

import numpy as np

from mios.control import kernels
from mios.control.command import Command
from mios.errors import ValidationError
from mios.jit import entry
from mios.types import N_JOINTS, Percept, Vec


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
        # the state, as views into one buffer (the kernel takes it in one argument)
        st = self._state = np.zeros(kernels.CART_SIZE)
        self.tau = st[kernels.CART_TAU : kernels.CART_TAU + N_JOINTS]  # (7,) output
        self.F = st[kernels.CART_F : kernels.CART_F + 6]  # (6,) commanded wrench on the environment
        self.e = st[kernels.CART_E : kernels.CART_E + 6]  # (6,) pose error [m, rad]
        self.edot = st[kernels.CART_EDOT : kernels.CART_EDOT + 6]
        self.D = st[kernels.CART_D : kernels.CART_D + 6]
        self.h_i = st[kernels.CART_H : kernels.CART_H + 6]  # force-error integral, eq. 2.6
        self._lam_diag = st[kernels.CART_LAM : kernels.CART_LAM + 6]
        self._lam_diag[:] = 1.0
        self._cycle = 0
        # work arrays of the Λ refresh (kernels.lambda_diag)
        self._L_M = np.zeros((N_JOINTS, N_JOINTS))
        self._W = np.zeros((6, N_JOINTS))
        self._A6 = np.zeros((6, 6))
        self._L_A = np.zeros((6, 6))
        self._e6 = np.zeros(6)
        # the cycle kernel's entry point for this state and the percept/Command types (mios.jit)
        t = Percept()
        self._k_cycle = entry(
            kernels.cartesian_cycle, t.O_T_EE, t.O_dP_EE, t.O_F_ext, t.J, t.JJt_L, t.q, t.dq, t.c,
            Command().buffer, self._state, float(zeta), float(k_p_force), float(k_i_force), dt_s,
            float(integral_limit_N), float(K_null), self.D_null,
        )  # fmt: skip

    def initialize(self, p: Percept) -> None:
        self.h_i[:] = 0.0
        self._update_lambda(p)
        self._cycle = 0  # the refresh phase restarts with the controller (deterministic restarts)

    def _update_lambda(self, p: Percept) -> None:
        """The diagonal of Λ = (J M⁻¹ Jᵀ + 10⁻⁹ I)⁻¹ (Cholesky factorisations, no allocation)."""
        kernels.lambda_diag(p.M, p.J, 1e-9, self._L_M, self._W, self._A6, self._L_A, self._e6, self._lam_diag)

    def step(self, p: Percept, c: Command) -> Vec:
        if self._cycle % 10 == 0:  # Λ varies slowly with q: refresh at 100 Hz
            self._update_lambda(p)
        self._cycle += 1
        self._k_cycle(
            p.O_T_EE, p.O_dP_EE, p.O_F_ext, p.J, p.JJt_L, p.q, p.dq, p.c, c.buffer, self._state,
            self.zeta, self.k_p, self.k_i, self.dt, self.integral_limit, self.K_null, self.D_null,
        )  # fmt: skip
        return self.tau
