"""The Pinocchio model against maths (finite differences) and against the MuJoCo plant."""

import mujoco
import numpy as np
import pytest

from mios.body.mujoco_body import MujocoBody
from mios.model.panda import Q_READY, PandaModel


@pytest.fixture(scope="module")
def model() -> PandaModel:
    return PandaModel()


@pytest.fixture(scope="module")
def body() -> MujocoBody:
    return MujocoBody("table")


def random_qs(model: PandaModel, n: int, seed: int = 1) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = model.q_min + 0.2, model.q_max - 0.2
    return [rng.uniform(lo, hi) for _ in range(n)]


def test_jacobian_matches_finite_differences(model: PandaModel) -> None:
    eps = 1e-6
    for q in random_qs(model, 5):
        J = model.jacobian(q)
        T0 = model.fk(q)
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = eps
            T1 = model.fk(q + dq)
            v = (T1[:3, 3] - T0[:3, 3]) / eps
            dR = T1[:3, :3] @ T0[:3, :3].T
            w = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / (2 * eps)
            np.testing.assert_allclose(J[:3, i], v, atol=1e-5)
            np.testing.assert_allclose(J[3:, i], w, atol=1e-5)


def test_fk_agrees_with_mujoco_plant(model: PandaModel, body: MujocoBody) -> None:
    m, d = body.model, body.data
    for q in random_qs(model, 5, seed=2):
        d.qpos[:7] = q
        mujoco.mj_kinematics(m, d)
        T_mj = body.tcp_pose()
        T_pin = model.fk(q)
        np.testing.assert_allclose(T_pin[:3, 3], T_mj[:3, 3], atol=1e-9)
        np.testing.assert_allclose(T_pin[:3, :3], T_mj[:3, :3], atol=1e-9)


def test_mass_matrix_and_gravity_agree_with_mujoco(model: PandaModel, body: MujocoBody) -> None:
    m, d = body.model, body.data
    for q in random_qs(model, 3, seed=3):
        d.qpos[:7] = q
        d.qpos[7:9] = 0.0
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        M_full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_full)
        M_mj = M_full[:7, :7] - np.diag(m.dof_armature[:7])
        model.update(q, np.zeros(7))
        np.testing.assert_allclose(model.M, model.M.T)
        assert np.all(np.linalg.eigvalsh(model.M) > 0)
        # fingers locked in Pinocchio vs. free in MuJoCo: tiny mass differences only
        np.testing.assert_allclose(model.M, M_mj, atol=2e-3)
        # MuJoCo's gravity compensation force is exactly the gravity torque of the robot bodies
        np.testing.assert_allclose(model.g, d.qfrc_gravcomp[:7], atol=2e-3)


def test_update_fills_percept_without_allocating_new_arrays(model: PandaModel) -> None:
    from mios.types import Percept

    p = Percept()
    ids = [id(p.J), id(p.M), id(p.O_T_EE)]
    p.q[:] = Q_READY
    p.dq[:] = 0.1
    model.update_percept(p)
    assert [id(p.J), id(p.M), id(p.O_T_EE)] == ids
    np.testing.assert_allclose(p.O_dP_EE, p.J @ p.dq)
    np.testing.assert_allclose(p.O_T_EE, model.fk(Q_READY), atol=1e-12)


def test_percept_terms_equal_pinocchios_own_getters(model: PandaModel) -> None:
    """The compiled assembly (views of Pinocchio's data, the frame Jacobian shifted from the joint
    Jacobians) against Pinocchio's getFrameJacobian, oMf, M, nle and computeGeneralizedGravity."""
    import pinocchio as pin

    from mios.types import Percept

    ref = model.model.createData()
    fid = model.ee_frame_id
    p = Percept()
    rng = np.random.default_rng(7)
    for q in random_qs(model, 40, seed=4):
        dq = rng.normal(0.0, 1.0, 7)
        p.q[:], p.dq[:] = q, dq
        model.update_percept(p)
        pin.computeAllTerms(model.model, ref, q, dq)
        pin.updateFramePlacement(model.model, ref, fid)
        J = pin.getFrameJacobian(model.model, ref, fid, pin.LOCAL_WORLD_ALIGNED)
        g = pin.computeGeneralizedGravity(model.model, model.model.createData(), q)
        np.testing.assert_allclose(p.J, J, atol=1e-12)
        np.testing.assert_allclose(p.O_T_EE, ref.oMf[fid].homogeneous, atol=1e-12)
        np.testing.assert_allclose(p.M, ref.M, atol=1e-12)
        np.testing.assert_allclose(p.g, g, atol=1e-9)
        np.testing.assert_allclose(p.c, ref.nle - g, atol=1e-9)
        np.testing.assert_allclose(p.O_dP_EE, J @ dq, atol=1e-12)
        model.update(q, dq)  # the model's own arrays: the same terms
        np.testing.assert_allclose(model.J, p.J, atol=0)
        np.testing.assert_allclose(model.M, p.M, atol=0)
