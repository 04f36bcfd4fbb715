"""The compiled 1 kHz kernels against plain numpy/scipy maths (seeded random inputs)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mios.control import kernels


def random_rotations(n: int, seed: int = 0) -> list[np.ndarray]:
    return list(Rotation.random(n, random_state=seed).as_matrix())


def test_rotvec_error_is_the_log_map() -> None:
    Rs = random_rotations(40, seed=1)
    out = np.zeros(3)
    for R_d, R in zip(Rs[:20], Rs[20:], strict=True):
        kernels.rotvec_error(R_d, R, out)
        expected = Rotation.from_matrix(R_d @ R.T).as_rotvec()
        np.testing.assert_allclose(out, expected, atol=1e-9)


@pytest.mark.parametrize("angle", [0.0, 1e-10, 1e-5, np.pi - 1e-3, np.pi - 1e-6])
def test_rotvec_error_near_singular_angles(angle: float) -> None:
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    R = Rotation.from_rotvec(axis * angle).as_matrix()
    out = np.zeros(3)
    kernels.rotvec_error(R, np.eye(3), out)
    np.testing.assert_allclose(np.linalg.norm(out), angle, atol=1e-5)
    if angle > 1e-6:
        np.testing.assert_allclose(np.abs(out / np.linalg.norm(out)), np.abs(axis), atol=1e-3)


def test_rotate_by_rotvec_is_rodrigues() -> None:
    rng = np.random.default_rng(2)
    out = np.zeros((3, 3))
    for R in random_rotations(10, seed=3):
        w = rng.normal(size=3)
        kernels.rotate_by_rotvec(w, R, out)
        np.testing.assert_allclose(out, Rotation.from_rotvec(w).as_matrix() @ R, atol=1e-12)


def test_cholesky_solve_and_external_wrench() -> None:
    rng = np.random.default_rng(4)
    L = np.zeros((6, 6))
    work = np.zeros((6, 6))
    for _ in range(10):
        J = rng.normal(size=(6, 7))
        tau = rng.normal(size=7)
        F = np.zeros(6)
        kernels.external_wrench(J, tau, 1e-4, L, work, F)
        A = J @ J.T + 1e-4 * np.eye(6)
        np.testing.assert_allclose(L @ L.T, A, atol=1e-10)
        np.testing.assert_allclose(F, -np.linalg.solve(A, J @ tau), atol=1e-9)


def test_lambda_diag_is_the_operational_space_inertia() -> None:
    """diag((J M⁻¹ Jᵀ + reg I)⁻¹) against numpy's LU solve and inverse, on random SPD M and J
    (also nearly singular J: the regularisation keeps it finite)."""
    rng = np.random.default_rng(5)
    L_M, W, A, L_A, e, out = (
        np.zeros((7, 7)),
        np.zeros((6, 7)),
        np.zeros((6, 6)),
        np.zeros((6, 6)),
        np.zeros(6),
        np.zeros(6),
    )
    for i in range(20):
        B = rng.normal(size=(7, 7))
        M = B @ B.T + 0.1 * np.eye(7)
        J = rng.normal(size=(6, 7))
        if i % 5 == 4:
            J[5] = J[4] * (1 + 1e-9)  # rank deficient
        kernels.lambda_diag(M, J, 1e-9, L_M, W, A, L_A, e, out)
        expected = np.diag(np.linalg.inv(J @ np.linalg.solve(M, J.T) + 1e-9 * np.eye(6)))
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(out, expected, rtol=1e-6 if i % 5 == 4 else 1e-10)


def test_limit_toward_clips_value_and_rate() -> None:
    cur = np.zeros(4)
    acted = kernels.limit_toward(
        cur, np.array([5.0, -5.0, 0.05, 0.0]), np.full(4, -1.0), np.full(4, 1.0), np.full(4, 0.1)
    )
    assert acted
    np.testing.assert_allclose(cur, [0.1, -0.1, 0.05, 0.0])
    for _ in range(20):
        kernels.limit_toward(
            cur, np.array([5.0, -5.0, 0.05, 0.0]), np.full(4, -1.0), np.full(4, 1.0), np.full(4, 0.1)
        )
    np.testing.assert_allclose(cur, [1.0, -1.0, 0.05, 0.0])


def test_command_buffer_offsets_match_the_command_layout() -> None:
    """The offsets stage 1's kernel uses are where Command keeps each field."""
    from mios.control.command import Command

    c = Command()
    for name, off, size in (
        ("O_T_EE_d", kernels.CMD_T, 16), ("O_dP_EE_d", kernels.CMD_TW, 6), ("K_x", kernels.CMD_GW, 6),
        ("F_d", kernels.CMD_F_D, 6), ("F_ff", kernels.CMD_F_FF, 6), ("force_axes", kernels.CMD_AXES, 6),
        ("q_d", kernels.CMD_QD, 7), ("dq_d", kernels.CMD_DQD, 7), ("K_q", kernels.CMD_KQ, 7),
        ("q_null", kernels.CMD_QNULL, 7),
    ):  # fmt: skip
        view = getattr(c, name)
        assert np.shares_memory(view, c.buffer[off : off + size]) and view.size == size, name
        view.reshape(-1)[:] = np.arange(size) + off
        np.testing.assert_array_equal(c.buffer[off : off + size], np.arange(size) + off)
    assert c.buffer.size == kernels.CMD_SIZE
