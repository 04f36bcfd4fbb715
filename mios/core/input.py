"""The input processor (GGTWreP eq. 3.6): body state + robot model → the full percept Ω.

Ω's measured part comes from the body; the model part (FK, twist, J, M, C, g) from Pinocchio;
the external wrench O_F_ext from τ_ext through the Jacobian: the contact wrench on the robot
F_c solves Jᵀ F_c = τ_ext in the damped least-squares sense, and O_F_ext = -F_c is the wrench
the robot exerts on the environment (the sign convention of eq. 2.5; see mios.types).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mios.body.protocol import Body
from mios.control import kernels
from mios.jit import entry
from mios.model.panda import PandaModel
from mios.types import Percept

DLS_LAMBDA = 1e-4


class InputProcessor:
    def __init__(self, body: Body, model: PandaModel) -> None:
        self.body = body
        self.model = model
        self._work = np.zeros((6, 6))
        t = Percept()  # the percept's array types, for the kernel's entry point (mios.jit)
        self._k_wrench = entry(
            kernels.external_wrench, t.J, t.tau_ext, DLS_LAMBDA, t.JJt_L, self._work, t.O_F_ext
        )

    def update(self, p: Percept, reader: Callable[[Percept], None] | None = None) -> None:
        """Ω from a fresh reading of the body (``reader`` instead of ``body.read``: a coasting
        body's ``read_at_rest``)."""
        (reader or self.body.read)(p)
        self.model.update_percept(p)
        # L = chol(J Jᵀ + λI) (kept in Ω for the nullspace projection); O_F_ext = -(J Jᵀ+λI)⁻¹ J τ_ext
        self._k_wrench(p.J, p.tau_ext, DLS_LAMBDA, p.JJt_L, self._work, p.O_F_ext)
