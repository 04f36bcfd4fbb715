"""What the simulated Panda senses of external forces: τ_ext as Franka's estimate gives it.

The real robot does not measure contact forces: it estimates τ_ext from its joint torque sensors
and its dynamic model (libfranka ``tau_ext_hat_filtered``, "low-pass filtered torques generated
by external forces on the joints") and maps it through the Jacobian to the end-effector wrench
(``O_F_ext_hat_K``). The estimate is biased (model and sensor offsets: Franka answers that a
perfectly calibrated arm still reads non-zero ``O_F_ext_hat_K`` without any contact, from joint
friction and a dynamic model "averaged across many robots" — frankarobotics/franka_ros#404),
noisy, and filtered. This module gives the simulated τ_ext those three properties:

    τ_ext,sensed = LPF( τ_ext,true − J₀ᵀ (b + σ ⊙ n_k) )

- b (6,): a wrench bias drawn at every scene reset (from the reset's seed), uniform in
  ±``BIAS_F_N`` per force axis and ±``BIAS_M_NM`` per moment axis. ``BIAS_F_N`` = 0.8 N is the
  Panda datasheet's *relative force accuracy* (Franka Emika, "Panda — Datasheet",
  https://download.franka.de/Datasheet-EN.pdf, section "Sensing": force resolution < 0.05 N,
  relative force accuracy 0.8 N, force repeatability 0.15 N, force noise (RMS) 0.035 N, torque
  resolution 0.02 Nm). The datasheet gives no moment accuracy; ``BIAS_M_NM`` takes the force
  figure at a 0.1 m lever (our assumption, stated as such);
- n_k: white Gaussian noise, scaled so that *after* the filter the wrench has the datasheet's
  RMS noise, ``NOISE_F_N`` = 0.035 N per force axis (moments: ``NOISE_M_NM``, same 0.1 m lever);
- J₀ (6×7): the TCP Jacobian at the reset configuration. Bias and noise are defined as a wrench
  (as the datasheet specifies them) and enter τ_ext through J₀ᵀ, so that the input processor's
  O_F_ext = −(J Jᵀ)⁻¹ J τ_ext shows them as specified near the reset pose; the scenes move the
  arm by centimetres, where J stays close to J₀;
- LPF: first order, ``CUTOFF_HZ`` = 100 Hz (libfranka documents that the estimate is low-pass
  filtered but not the cutoff; 100 Hz is our choice). The true signal passes the same filter, so
  contacts are seen with the filter's lag (1.6 ms time constant), as on the robot.

``scale`` (the scenes' ``sensor_noise`` parameter) multiplies b and σ; 0 is ideal sensing (τ_ext
exactly MuJoCo's constraint and applied forces, no filter). The noise is drawn into a
preallocated buffer at reset; a cycle is one numba call with no allocation (`sense_step`).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from mios.errors import ValidationError
from mios.jit import JIT_OPTIONS, entry

nb: Any = numba

_JIT = JIT_OPTIONS

BIAS_F_N = 0.8  # Panda datasheet: relative force accuracy
NOISE_F_N = 0.035  # Panda datasheet: force noise (RMS)
LEVER_M = 0.1  # moments from the force figures at this lever (assumption: no datasheet value)
BIAS_M_NM = BIAS_F_N * LEVER_M
NOISE_M_NM = NOISE_F_N * LEVER_M
CUTOFF_HZ = 100.0
NOISE_BUFFER = 8192  # cycles of pre-drawn noise (8.2 s at 1 kHz), cycled


# the model's float block: J₀ᵀ (7×6, row-major), bias (6), filter state (7), α, noise index
B_JT, B_BIAS, B_FILT, B_ALPHA, B_K = 0, 42, 48, 55, 56
B_SIZE = 57


@nb.njit(**_JIT)
def sense_step(tau_true: np.ndarray, blk: np.ndarray, noise: np.ndarray, out: np.ndarray) -> None:
    """out (7,) = LPF(τ_true − J₀ᵀ (bias + noise[k])), noise (N, 6) already scaled; k advances."""
    k = int(blk[B_K])
    alpha = blk[B_ALPHA]
    for j in range(7):
        e = 0.0
        for i in range(6):
            e += blk[B_JT + 6 * j + i] * (blk[B_BIAS + i] + noise[k, i])
        f = alpha * blk[B_FILT + j] + (1.0 - alpha) * (tau_true[j] - e)
        blk[B_FILT + j] = f
        out[j] = f
    k += 1
    blk[B_K] = 0.0 if k >= noise.shape[0] else float(k)


class ForceSensing:
    """The sensing model's state: bias, noise buffer, filter. Not thread-safe (the loop owns it)."""

    def __init__(self, dt_s: float) -> None:
        self.dt_s = dt_s
        self.alpha = math.exp(-2.0 * math.pi * CUTOFF_HZ * dt_s)
        # σ before the filter so that the filtered noise has the specified RMS:
        # var_out = (1 − α)/(1 + α) · var_in for a first-order filter on white noise
        self.gain_raw = math.sqrt((1.0 + self.alpha) / (1.0 - self.alpha))
        self.scale = 1.0
        self.blk = np.zeros(B_SIZE)
        self.JT0 = self.blk[B_JT:B_BIAS].reshape(7, 6)
        self.bias = self.blk[B_BIAS:B_FILT]
        self.filt = self.blk[B_FILT:B_ALPHA]
        self.blk[B_ALPHA] = self.alpha
        self.noise = np.zeros((NOISE_BUFFER, 6))
        self._rest_k = NOISE_BUFFER // 2
        # the cycle's kernel for these buffers and (7,) float64 torques (mios.jit)
        self._k_step = entry(sense_step, np.zeros(7), self.blk, self.noise, np.zeros(7))

    @property
    def sigma(self) -> np.ndarray:
        """The modelled RMS of the sensed wrench's noise (6,), N and Nm (after the filter)."""
        return self.scale * np.array([NOISE_F_N] * 3 + [NOISE_M_NM] * 3)

    def reset(self, scale: float, seed: int, J0: np.ndarray, tau_true: np.ndarray) -> None:
        """New bias and noise from ``seed`` (deterministic), J₀ (6, 7) at the reset pose; the
        filter starts settled on the current reading."""
        if not (math.isfinite(scale) and scale >= 0.0):
            raise ValidationError(
                "sensor_noise", f"must be a finite number ≥ 0, got {scale!r}", valid="a finite number ≥ 0"
            )
        self.scale = float(scale)
        self.JT0[:] = J0.T
        rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 0x5E45])
        lim = np.array([BIAS_F_N] * 3 + [BIAS_M_NM] * 3)
        self.bias[:] = scale * rng.uniform(-lim, lim)
        sig = scale * self.gain_raw * np.array([NOISE_F_N] * 3 + [NOISE_M_NM] * 3)
        self.noise[:] = rng.standard_normal((NOISE_BUFFER, 6)) * sig
        self.filt[:] = tau_true - self.JT0 @ self.bias
        self.blk[B_K] = 0.0
        self._rest_k = NOISE_BUFFER // 2  # the samples at rest: another stretch of the buffer

    def step(self, tau_true: np.ndarray, out: np.ndarray) -> None:
        if self.scale == 0.0:
            out[:] = tau_true
            return
        self._k_step(tau_true, self.blk, self.noise, out)

    def sample_at_rest(self, tau_true: np.ndarray, out: np.ndarray) -> None:
        """A reading while the body coasts (:mod:`mios.body.rest`): the settled estimate with one
        fresh sample of the *filtered* noise, out = τ_true − J₀ᵀ (b + σ ⊙ n). Readings at rest are
        ≥ 10 ms apart, ≫ the filter's 1.6 ms time constant, so independent samples are what the
        filter would give; the noise comes from its own index, and the filter state and the
        stepping index are left alone (an idle pause of any length does not change what the next
        stepped cycle senses)."""
        if self.scale == 0.0:
            out[:] = tau_true
            return
        n = self.noise[self._rest_k] / self.gain_raw
        self._rest_k = (self._rest_k + 1) % NOISE_BUFFER
        out[:] = tau_true - self.JT0 @ (self.bias + n)


def warm_up() -> None:
    s = ForceSensing(0.001)
    s.scale = 1.0
    z = np.zeros(7)
    s.step(z, np.zeros(7))
