"""The robot model: the Panda arm through Pinocchio (FK, zero Jacobian, M, Coriolis, gravity).

One ``PandaModel`` per thread: it owns one Pinocchio ``model`` and one ``data``, created once.
``update(q, dq)`` evaluates every term the controllers need in one pass and writes them into
preallocated arrays (or straight into a :class:`~mios.types.Percept`).

Frames: base frame O = `panda_link0`; end effector EE = `panda_hand_tcp` (the centre between the
fingertips, 0.1034 m beyond the flange, as Franka's default EE frame); flange F = `panda_link8`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from mios.errors import ModelError
from mios.jit import entry
from mios.model import kernels
from mios.model.assets import ARM_JOINTS, FINGER_JOINTS, FLANGE_FRAME, TCP_FRAME, panda_urdf_path
from mios.types import N_JOINTS, Percept, Vec

#: A comfortable ready pose (Franka's "ready" configuration), rad.
Q_READY = np.array([0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398])
TAU_MAX_NM = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
DQ_MAX_RADPS = np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])


class PandaModel:
    """Rigid-body model of the 7-DoF arm (fingers locked), built once from the shared URDF."""

    def __init__(self, urdf_path: str | None = None, ee_frame: str = TCP_FRAME) -> None:
        path = str(urdf_path or panda_urdf_path())
        try:
            full = pin.buildModelFromUrdf(path)
            locked = [full.getJointId(n) for n in FINGER_JOINTS]
            self.model = pin.buildReducedModel(full, locked, pin.neutral(full))
        except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
            raise ModelError(f"cannot build the Panda model from {path}: {exc}") from exc
        names = [self.model.names[i] for i in range(1, self.model.njoints)]
        if tuple(names) != ARM_JOINTS:
            raise ModelError(f"unexpected joints in {path}: {names}")
        if not self.model.existFrame(ee_frame):
            raise ModelError(f"frame {ee_frame!r} not in the model")
        self.data = self.model.createData()
        self.ee_frame_id = self.model.getFrameId(ee_frame)
        self.flange_frame_id = self.model.getFrameId(FLANGE_FRAME)
        self.q_min = np.array(self.model.lowerPositionLimit)  # (7,) rad
        self.q_max = np.array(self.model.upperPositionLimit)  # (7,) rad
        self.tau_max = TAU_MAX_NM.copy()
        self.dq_max = DQ_MAX_RADPS.copy()
        # outputs, preallocated
        self.O_T_EE = np.eye(4)  # (4,4)
        self.J = np.zeros((6, N_JOINTS))  # (6,7) zero Jacobian at EE, [v; ω] in O
        self.M = np.zeros((N_JOINTS, N_JOINTS))  # (7,7)
        self.c = np.zeros(N_JOINTS)  # (7,) C(q, dq) dq
        self.g = np.zeros(N_JOINTS)  # (7,)
        self.O_dP_EE = np.zeros(6)  # (6,) EE twist
        # Pinocchio's data arrays, read in place by the kernel (views, fixed for the data's
        # life: computeAllTerms writes into them; tests compare with Pinocchio's own getters)
        oMf = self.data.oMf[self.ee_frame_id]  # a reference into data.oMf, not a copy
        self._R, self._pos = oMf.rotation, oMf.translation
        self._M, self._nle, self._g, self._J_world = self.data.M, self.data.nle, self.data.g, self.data.J
        supported = set(self.model.supports[self.model.frames[self.ee_frame_id].parentJoint])
        self._support = np.array([1 if j in supported else 0 for j in range(1, 1 + N_JOINTS)], np.int8)
        # the kernel's entry point for these views and the percept's array types (mios.jit)
        t = Percept()
        self._k_frame_terms = entry(
            kernels.frame_terms, self._J_world, self._support, self._R, self._pos, self._M, self._nle,
            self._g, t.dq, t.O_T_EE, t.J, t.M, t.c, t.g, t.O_dP_EE,
        )  # fmt: skip

    def _evaluate(self, q: Vec, dq: Vec) -> None:
        m, d = self.model, self.data
        # M, nle, g (computeAllTerms includes the generalized gravity), the joints' world
        # Jacobians and placements; then the one frame the percept needs
        pin.computeAllTerms(m, d, q, dq)
        pin.updateFramePlacement(m, d, self.ee_frame_id)

    def update(self, q: Vec, dq: Vec) -> None:
        """Evaluate FK, Jacobian, M, Coriolis and gravity at (q, dq) into this model's arrays."""
        self._evaluate(q, dq)
        kernels.frame_terms(
            self._J_world, self._support, self._R, self._pos, self._M, self._nle, self._g, dq,
            self.O_T_EE, self.J, self.M, self.c, self.g, self.O_dP_EE,
        )  # fmt: skip

    def update_percept(self, p: Percept) -> None:
        """The input processor's model part: fill Ω's model terms, pose and twist from q, dq
        (straight into the percept's arrays; this model's own arrays are left as they were)."""
        self._evaluate(p.q, p.dq)
        self._k_frame_terms(
            self._J_world, self._support, self._R, self._pos, self._M, self._nle, self._g, p.dq,
            p.O_T_EE, p.J, p.M, p.c, p.g, p.O_dP_EE,
        )  # fmt: skip

    # --- convenience (allocating; not for the 1 kHz path) -------------------------------------
    def fk(self, q: Vec, frame: str = TCP_FRAME) -> Vec:
        """Pose of ``frame`` at ``q`` as a new (4,4) array."""
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, q)
        fid = m.getFrameId(frame)
        pin.updateFramePlacement(m, d, fid)
        return np.array(d.oMf[fid].homogeneous)

    def jacobian(self, q: Vec) -> Vec:
        """Zero Jacobian (6,7) at the EE for ``q`` as a new array."""
        m, d = self.model, self.data
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        return np.array(pin.getFrameJacobian(m, d, self.ee_frame_id, pin.LOCAL_WORLD_ALIGNED))

    def ik(self, O_T_EE_goal: Vec, q0: Vec, iters: int = 200, tol: float = 1e-6) -> Vec:
        """Damped least-squares inverse kinematics for the EE; raises ModelError if it fails."""
        q = np.array(q0, dtype=float)
        goal = pin.SE3(O_T_EE_goal[:3, :3], O_T_EE_goal[:3, 3])
        for _ in range(iters):
            cur = pin.SE3(self.fk(q))
            err = pin.log6(cur.actInv(goal)).vector  # local frame error
            if np.linalg.norm(err) < tol:
                return q
            Jl = pin.computeFrameJacobian(self.model, self.data, q, self.ee_frame_id, pin.LOCAL)
            dq = Jl.T @ np.linalg.solve(Jl @ Jl.T + 1e-6 * np.eye(6), err)
            q = np.clip(q + dq, self.q_min, self.q_max)
        raise ModelError("inverse kinematics did not converge", goal=O_T_EE_goal.tolist())
