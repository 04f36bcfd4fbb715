"""Compiled kernels of the robot model's 1 kHz path (numba, cached on disk like
:mod:`mios.control.kernels`).

Pinocchio's ``computeAllTerms`` evaluates M, the nonlinear effects, g and every joint's Jacobian
in one pass; what the percept needs from that is assembled here in one call, reading Pinocchio's
data arrays in place (no Python-side getters, no temporaries).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from mios.jit import JIT_OPTIONS

nb: Any = numba  # numba's decorators are untyped for mypy

_JIT = JIT_OPTIONS


@nb.njit(**_JIT)
def frame_terms(
    J_world: np.ndarray,
    support: np.ndarray,
    R: np.ndarray,
    pos: np.ndarray,
    M_in: np.ndarray,
    nle: np.ndarray,
    g_in: np.ndarray,
    dq: np.ndarray,
    O_T_EE: np.ndarray,
    J: np.ndarray,
    M: np.ndarray,
    c: np.ndarray,
    g: np.ndarray,
    O_dP_EE: np.ndarray,
) -> None:
    """The model part of Ω for one frame with world rotation ``R`` (3,3) and origin ``pos`` (3,).

    ``J_world`` (6,n): the joints' Jacobians in the world frame (Pinocchio's ``data.J``: the
    spatial velocity [v; ω] of the body, v taken at the world origin); ``support[k]`` is 1 where
    joint k moves the frame. Outputs: ``J`` the frame's Jacobian in LOCAL_WORLD_ALIGNED (linear
    velocity of the frame origin: v + ω × pos, and ω), ``O_T_EE`` the frame pose, ``M`` (mirrored
    from its upper triangle), ``c`` = nle − g (Coriolis and centrifugal torques), ``g``,
    ``O_dP_EE`` = J dq."""
    n = J.shape[1]
    px, py, pz = pos[0], pos[1], pos[2]
    for k in range(n):
        if support[k] == 0:
            for r in range(6):
                J[r, k] = 0.0
            continue
        wx, wy, wz = J_world[3, k], J_world[4, k], J_world[5, k]
        J[0, k] = J_world[0, k] + wy * pz - wz * py
        J[1, k] = J_world[1, k] + wz * px - wx * pz
        J[2, k] = J_world[2, k] + wx * py - wy * px
        J[3, k] = wx
        J[4, k] = wy
        J[5, k] = wz
    for i in range(3):
        for j in range(3):
            O_T_EE[i, j] = R[i, j]
        O_T_EE[i, 3] = pos[i]
        O_T_EE[3, i] = 0.0
    O_T_EE[3, 3] = 1.0
    for i in range(n):
        for j in range(i, n):
            m = M_in[i, j]
            M[i, j] = m
            M[j, i] = m
        c[i] = nle[i] - g_in[i]
        g[i] = g_in[i]
    for r in range(6):
        s = 0.0
        for k in range(n):
            s += J[r, k] * dq[k]
        O_dP_EE[r] = s
