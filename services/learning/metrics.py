"""Learning metrics of the thesis (Sec. 2.4.2, seed lines 1090-1145).

All functions take plain sequences and return floats or numpy arrays. A *cost sequence* is the
cost of every trial of one experiment in chronological order (failures already penalised, e.g.
``t_max + heuristic``); ``durations`` optionally gives each trial's duration so that curves and
integrals run over time instead of trial count.

Public API
----------
``best_so_far(costs)`` Q_c,m, eq. 2.31
``confidence_halfwidth(values, confidence=0.9)`` i_c = Z s / sqrt(n), eq. 2.32
``mean_with_ci(curves, confidence=0.9) -> (mean, halfwidth)`` eq. 2.33 over repeats
``alsr(successes, window=1)`` average learning success rate, eq. 2.34
``learning_effort(costs, durations=None)`` LE, eq. 2.35
``learning_effort_ratio(costs_raw, costs_prior, durations_raw=None, durations_prior=None)`` LER,
    eq. 2.36
``empirical_transferability(ler_self, ler_other)`` ET, eq. 2.37
``time_to_learn(costs, tolerance, durations=None)`` and ``speedup(costs_raw, costs_prior, tolerance,
    durations_raw=None, durations_prior=None)``, Sec. 2.4.2.5
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.stats import norm

from mios.errors import ValidationError


def _array(values: object, field: str) -> np.ndarray:
    try:
        return np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValidationError(field, f"must be numbers of equal lengths ({exc})") from exc


def _costs(costs: Sequence[float] | np.ndarray, field: str = "costs") -> np.ndarray:
    c = _array(costs, field).reshape(-1)
    if c.size == 0:
        raise ValidationError(field, "needs at least one trial")
    if not np.all(np.isfinite(c)):
        raise ValidationError(field, "must be finite")
    return c


def _durations(durations: Sequence[float] | np.ndarray | None, n: int, field: str) -> np.ndarray:
    if durations is None:
        return np.ones(n)
    d = _array(durations, field).reshape(-1)
    if d.shape != (n,):
        raise ValidationError(field, f"needs one duration per trial ({n})")
    if not np.all(np.isfinite(d)) or np.any(d < 0):
        raise ValidationError(field, "must be finite and >= 0")
    return d


def best_so_far(costs: Sequence[float] | np.ndarray) -> np.ndarray:
    """Monotonically decreasing cost Q_c,m (eq. 2.31): the lowest cost seen up to each trial.

    The printed eq. 2.31 compares with the previous *raw* cost; the text ("always has the lowest
    already seen cost value") defines the running minimum, which is what is computed.
    """
    return np.minimum.accumulate(_costs(costs))


def confidence_halfwidth(values: Sequence[float] | np.ndarray, confidence: float = 0.9) -> float:
    """i_c = Z s / sqrt(n) (eq. 2.32), ``s`` the sample standard deviation, two-sided Z."""
    v = _costs(values, "values")
    if not 0 < confidence < 1:
        raise ValidationError("confidence", "must be in (0, 1)", valid="e.g. 0.9 or 0.95")
    if v.size < 2:
        return 0.0
    z = float(norm.ppf(0.5 + confidence / 2))
    return z * float(np.std(v, ddof=1)) / float(np.sqrt(v.size))


def mean_with_ci(
    curves: Sequence[Sequence[float]] | np.ndarray, confidence: float = 0.9
) -> tuple[np.ndarray, np.ndarray]:
    """Average cost over ``n`` repeated experiments and its confidence half-width (eq. 2.33).

    ``curves`` is ``(n, trials)``, e.g. one Q_c,m curve per repeat; returns ``(mean, i_c)`` per
    trial, so the band is ``mean ± i_c``.
    """
    a = _array(curves, "curves")
    if a.ndim != 2 or a.shape[1] == 0:
        raise ValidationError("curves", "must be (repeats, trials) with equal lengths")
    if not np.all(np.isfinite(a)):
        raise ValidationError("curves", "must be finite")
    half = np.array([confidence_halfwidth(a[:, t], confidence) for t in range(a.shape[1])])
    return a.mean(axis=0), half


def alsr(successes: npt.ArrayLike, window: int = 1) -> np.ndarray:
    """Average learning success rate ALSR(t) = 1/n sum_l Q_s,l(t) (eq. 2.34).

    ``successes`` is ``(n_e, trials)``: the success indicator of trial ``t`` in repeat ``l``.
    ``window > 1`` additionally averages over the last ``window`` trials (the time-window
    averaging of Fig. 4.11); the first values average over the trials available.
    """
    s = _array(successes, "successes")
    if s.ndim == 1:
        s = s.reshape(1, -1)
    if s.ndim != 2 or s.shape[1] == 0:
        raise ValidationError("successes", "must be (repeats, trials)")
    if window < 1:
        raise ValidationError("window", "must be >= 1")
    rate = s.mean(axis=0)
    if window == 1:
        return rate
    c = np.concatenate([[0.0], np.cumsum(rate)])
    idx = np.arange(1, rate.size + 1)
    lo = np.maximum(idx - window, 0)
    return np.asarray((c[idx] - c[lo]) / (idx - lo))


def learning_effort(
    costs: Sequence[float] | np.ndarray, durations: Sequence[float] | np.ndarray | None = None
) -> float:
    """LE = integral of Q_c,m(t) dt over the data set (eq. 2.35).

    Q_c,m is a step function: after trial ``k`` it holds its value for that trial's duration
    (``durations``, default 1 per trial, i.e. LE = sum_k Q_c,m,k).
    """
    q = best_so_far(costs)
    return float(np.sum(q * _durations(durations, q.size, "durations")))


def learning_effort_ratio(
    costs_raw: Sequence[float] | np.ndarray,
    costs_prior: Sequence[float] | np.ndarray,
    durations_raw: Sequence[float] | np.ndarray | None = None,
    durations_prior: Sequence[float] | np.ndarray | None = None,
) -> float:
    """LER = (LE_prior - b) / (LE_raw - b) (eq. 2.36).

    ``costs_raw``: learning task i without prior knowledge (data set D_i); ``costs_prior``:
    learning i with prior knowledge from j (D_j). ``b = min(min Q_c,m,i * |D_i|, min Q_c,m,j *
    |D_j|)`` removes the bias of the minimum reachable cost (|D| is the number of trials, or the
    total duration with ``durations``). The printed equation has ``LE_i`` in numerator and
    denominator; the reading here follows the text: LER < 1 means the prior reduced the effort,
    LER_i,i (own prior) is the best case and LER grows with the transfer level, as ET (eq. 2.37)
    requires. LER >= 0 since b never exceeds either LE; ``nan`` for 0/0 and ``inf`` for x/0.
    """
    qi, qj = best_so_far(costs_raw), best_so_far(costs_prior)
    di = _durations(durations_raw, qi.size, "durations_raw")
    dj = _durations(durations_prior, qj.size, "durations_prior")
    b = min(float(qi.min() * di.sum()), float(qj.min() * dj.sum()))
    num = float(np.sum(qj * dj)) - b
    den = float(np.sum(qi * di)) - b
    if abs(den) < 1e-15:
        return float("nan") if abs(num) < 1e-15 else float("inf")
    return num / den


def empirical_transferability(ler_self: float, ler_other: float) -> float:
    """ET_i,j = min(LER_i,i / LER_i,j, 1) (eq. 2.37): LER of i with j's prior, relative to i's own."""
    if np.isnan(ler_self) or np.isnan(ler_other):
        return float("nan")
    if ler_other == 0:
        return 1.0  # j's prior left no effort above the bias: perfect transfer
    if np.isinf(ler_other):
        return 0.0
    return float(min(ler_self / ler_other, 1.0))


def time_to_learn(
    costs: Sequence[float] | np.ndarray,
    tolerance: float,
    durations: Sequence[float] | np.ndarray | None = None,
) -> float:
    """Learning time (Sec. 2.4.2.5): when the cost changes stay within ``tolerance`` from then on.

    The first trial ``k`` with ``Q_c,m(k) - Q_c,m(end) <= tolerance`` (the running minimum only
    falls, so every later change is smaller), returned as the number of trials up to and
    including ``k`` or, with ``durations``, the time elapsed until ``k`` finished. A natural
    ``tolerance`` is the confidence half-width of the final cost over repeats (eq. 2.32).
    """
    if not np.isfinite(tolerance) or tolerance < 0:
        raise ValidationError("tolerance", "must be finite and >= 0")
    q = best_so_far(costs)
    d = _durations(durations, q.size, "durations")
    k = int(np.argmax(q - q[-1] <= tolerance))
    return float(np.sum(d[: k + 1]))


def speedup(
    costs_raw: Sequence[float] | np.ndarray,
    costs_prior: Sequence[float] | np.ndarray,
    tolerance: float,
    durations_raw: Sequence[float] | np.ndarray | None = None,
    durations_prior: Sequence[float] | np.ndarray | None = None,
) -> float:
    """Learning speedup factor: raw learning time / learning time with prior knowledge (Sec. 2.4.2.5)."""
    t_raw = time_to_learn(costs_raw, tolerance, durations_raw)
    t_prior = time_to_learn(costs_prior, tolerance, durations_prior)
    return t_raw / t_prior if t_prior > 0 else float("inf")
