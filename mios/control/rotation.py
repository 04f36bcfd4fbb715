"""Small, allocation-light rotation helpers for the 1 kHz path (no scipy in the loop)."""

from __future__ import annotations

import math

import numpy as np

from mios.core.percept import Vec


def rotvec_error(R_d: Vec, R: Vec, out: Vec) -> Vec:
    """Rotation vector (3,) of R_d R^T in the base frame: the orientation error to close.

    Exact for all angles (log map of SO(3)), written with scalar maths to avoid allocation.
    """
    # E = R_d @ R.T, only the entries we need
    e00 = R_d[0, 0] * R[0, 0] + R_d[0, 1] * R[0, 1] + R_d[0, 2] * R[0, 2]
    e11 = R_d[1, 0] * R[1, 0] + R_d[1, 1] * R[1, 1] + R_d[1, 2] * R[1, 2]
    e22 = R_d[2, 0] * R[2, 0] + R_d[2, 1] * R[2, 1] + R_d[2, 2] * R[2, 2]
    e01 = R_d[0, 0] * R[1, 0] + R_d[0, 1] * R[1, 1] + R_d[0, 2] * R[1, 2]
    e10 = R_d[1, 0] * R[0, 0] + R_d[1, 1] * R[0, 1] + R_d[1, 2] * R[0, 2]
    e02 = R_d[0, 0] * R[2, 0] + R_d[0, 1] * R[2, 1] + R_d[0, 2] * R[2, 2]
    e20 = R_d[2, 0] * R[0, 0] + R_d[2, 1] * R[0, 1] + R_d[2, 2] * R[0, 2]
    e12 = R_d[1, 0] * R[2, 0] + R_d[1, 1] * R[2, 1] + R_d[1, 2] * R[2, 2]
    e21 = R_d[2, 0] * R[1, 0] + R_d[2, 1] * R[1, 1] + R_d[2, 2] * R[1, 2]
    c = max(-1.0, min(1.0, 0.5 * (e00 + e11 + e22 - 1.0)))
    vx, vy, vz = e21 - e12, e02 - e20, e10 - e01
    s = 0.5 * math.sqrt(vx * vx + vy * vy + vz * vz)  # sin θ
    theta = math.atan2(s, c)
    if theta < 1e-9:
        out[0], out[1], out[2] = 0.5 * vx, 0.5 * vy, 0.5 * vz
    elif math.pi - theta < 1e-4:
        # near π: axis from the diagonal
        ax = math.sqrt(max(0.0, (e00 + 1) / 2))
        ay = math.copysign(math.sqrt(max(0.0, (e11 + 1) / 2)), e01 + e10 if ax > 1e-6 else 1.0)
        az = math.copysign(math.sqrt(max(0.0, (e22 + 1) / 2)), e02 + e20 if ax > 1e-6 else e12 + e21)
        out[0], out[1], out[2] = theta * ax, theta * ay, theta * az
    else:
        k = theta / (2.0 * s)
        out[0], out[1], out[2] = k * vx, k * vy, k * vz
    return out


def rotvec_to_matrix(w: Vec) -> Vec:
    """Rodrigues' formula (allocating; for policies and tests)."""
    theta = float(np.linalg.norm(w))
    if theta < 1e-12:
        return np.eye(3)
    k = np.asarray(w) / theta
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(theta) * K + (1.0 - math.cos(theta)) * (K @ K)
