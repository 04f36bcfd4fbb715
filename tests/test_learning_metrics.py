"""Thesis metrics (Sec. 2.4.2) against values computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mios.errors import ValidationError
from services.learning import metrics as m

Z90 = 1.6448536269514722  # two-sided 90 % z-value


def test_best_so_far_is_the_running_minimum() -> None:
    assert m.best_so_far([3.0, 1.0, 2.0, 0.5, 4.0]).tolist() == [3.0, 1.0, 1.0, 0.5, 0.5]


def test_confidence_halfwidth_is_z_s_over_sqrt_n() -> None:
    # s of [1, 2, 3, 4] (ddof 1) = sqrt(5/3)
    assert m.confidence_halfwidth([1, 2, 3, 4], 0.9) == pytest.approx(Z90 * math.sqrt(5 / 3) / 2)
    assert m.confidence_halfwidth([1, 2, 3, 4], 0.95) == pytest.approx(
        1.959964 * math.sqrt(5 / 3) / 2, rel=1e-6
    )
    assert m.confidence_halfwidth([7.0]) == 0.0
    with pytest.raises(ValidationError, match="confidence"):
        m.confidence_halfwidth([1, 2], 1.5)


def test_mean_with_ci_over_repeats() -> None:
    mean, half = m.mean_with_ci([[1.0, 2.0, 0.0], [3.0, 4.0, 0.0]], 0.9)
    assert mean.tolist() == [2.0, 3.0, 0.0]
    # per trial s = sqrt(2), n = 2: i_c = Z
    assert half == pytest.approx([Z90, Z90, 0.0])
    with pytest.raises(ValidationError, match="curves"):
        m.mean_with_ci([[1.0, 2.0], [3.0]])  # ragged repeats


def test_alsr_averages_success_over_repeats_per_trial() -> None:
    s = [[1, 0, 1, 1], [1, 1, 0, 1]]
    assert m.alsr(s).tolist() == [1.0, 0.5, 0.5, 1.0]
    assert m.alsr(s, window=2).tolist() == [1.0, 0.75, 0.5, 0.75]
    assert m.alsr([True, False]).tolist() == [1.0, 0.0]


def test_learning_effort_integrates_the_best_so_far_curve() -> None:
    costs = [4.0, 2.0, 3.0, 1.0]  # Q_c,m = 4, 2, 2, 1
    assert m.learning_effort(costs) == 9.0
    assert m.learning_effort(costs, durations=[1.0, 2.0, 1.0, 0.5]) == 4 + 4 + 2 + 0.5


def test_learning_effort_ratio_removes_the_minimum_cost_bias() -> None:
    raw = [4.0, 3.0, 2.0, 1.0]  # LE 10, min 1 * |D| 4
    prior = [2.0, 1.0, 1.0, 1.0]  # LE 5, min 1 * 4
    assert m.learning_effort_ratio(raw, prior) == pytest.approx((5 - 4) / (10 - 4))
    # the prior that makes things worse gives LER > 1
    assert m.learning_effort_ratio(prior, raw) == pytest.approx(6.0)
    # b is the smaller of the two minimum areas: min(1 * 4, 0.5 * 4) = 2
    assert m.learning_effort_ratio(raw, [2.0, 0.5, 0.5, 0.5]) == pytest.approx((3.5 - 2) / (10 - 2))
    assert math.isnan(m.learning_effort_ratio([1.0, 1.0], [1.0, 1.0]))


def test_empirical_transferability_is_capped_at_one() -> None:
    assert m.empirical_transferability(0.1, 0.2) == 0.5
    assert m.empirical_transferability(0.3, 0.2) == 1.0
    assert m.empirical_transferability(0.1, float("inf")) == 0.0
    assert m.empirical_transferability(0.1, 0.0) == 1.0


def test_time_to_learn_and_speedup() -> None:
    raw = [5.0, 4.0, 3.0, 2.05, 2.0, 2.0]  # within 0.1 of the final 2.0 from trial 4 on
    prior = [2.05, 2.0, 2.0, 2.0, 2.0, 2.0]  # from trial 1 on
    assert m.time_to_learn(raw, 0.1) == 4.0
    assert m.time_to_learn(prior, 0.1) == 1.0
    assert m.speedup(raw, prior, 0.1) == 4.0
    # over time instead of trials: durations of the trials up to the learned one
    assert m.time_to_learn(raw, 0.1, durations=[2, 2, 2, 1, 1, 1]) == 7.0
    assert m.time_to_learn(raw, 0.0) == 5.0  # exact: when the final best first appeared


def test_metrics_reject_bad_input_naming_it() -> None:
    with pytest.raises(ValidationError, match="costs"):
        m.best_so_far([])
    with pytest.raises(ValidationError, match="costs"):
        m.learning_effort([1.0, float("nan")])
    with pytest.raises(ValidationError, match="durations"):
        m.learning_effort([1.0, 2.0], durations=[1.0])
    with pytest.raises(ValidationError, match="tolerance"):
        m.time_to_learn([1.0], -1.0)


def test_metrics_on_a_learning_run_tell_a_consistent_story() -> None:
    rng = np.random.default_rng(0)
    raw = np.maximum(1.0, 10.0 * np.exp(-np.arange(60) / 20.0)) + rng.random(60)
    prior = np.maximum(1.0, 3.0 * np.exp(-np.arange(60) / 5.0)) + rng.random(60)
    ler = m.learning_effort_ratio(raw, prior)
    assert 0.0 < ler < 0.5
    assert m.speedup(raw, prior, 0.2) > 1.0
    assert m.empirical_transferability(ler, ler) == 1.0
