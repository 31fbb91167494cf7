"""IQM and bootstrap intervals on hand-made numbers."""

from __future__ import annotations

import numpy as np
import pytest

from curiosity.experiments import stats


def test_iqm_is_the_mean_of_the_middle_half() -> None:
    assert stats.iqm([1, 2, 3, 4]) == pytest.approx(2.5)
    assert stats.iqm([4, 1, 3, 2]) == pytest.approx(2.5)  # order does not matter
    assert stats.iqm(range(1, 9)) == pytest.approx(np.mean([3, 4, 5, 6]))  # 25%-trimmed mean
    assert stats.iqm([0, 1, 1, 1, 1, 1, 1, 100]) == pytest.approx(1.0)  # robust to outliers


def test_iqm_interpolates_for_few_seeds() -> None:
    assert stats.iqm([5]) == pytest.approx(5.0)
    assert stats.iqm([1, 3]) == pytest.approx(2.0)
    # three seeds: the outer two count for a quarter of a seed each, (x1 + 4 x2 + x3) / 6
    assert stats.iqm([1, 2, 10]) == pytest.approx((1 + 8 + 10) / 6)
    assert stats.iqm([1, 2, 3, 4, 5]) == pytest.approx(3.0)
    assert np.isnan(stats.iqm([]))


def test_iqm_along_an_axis() -> None:
    scores = np.array([[1, 2, 3, 4], [10, 20, 30, 40]], dtype=float)
    assert np.allclose(stats.iqm(scores, axis=1), [2.5, 25.0])


def test_bootstrap_interval_contains_the_estimate_and_is_seeded() -> None:
    scores = [0.1, 0.4, 0.35, 0.8, 0.55, 0.2, 0.6]
    low, high = stats.bootstrap_ci(scores, stats.mean, seed=3)
    assert low < np.mean(scores) < high
    low, high = stats.bootstrap_ci(scores, stats.iqm, seed=3)
    assert low <= stats.iqm(scores) <= high
    assert stats.bootstrap_ci(scores, seed=3) == stats.bootstrap_ci(scores, seed=3)
    assert stats.bootstrap_ci(scores, seed=3) != stats.bootstrap_ci(scores, seed=4)
    assert stats.bootstrap_ci([0.5, 0.5, 0.5]) == (0.5, 0.5)
    assert np.isnan(stats.bootstrap_ci([np.nan])[0])


def test_stratified_bootstrap_keeps_each_stratum_whole() -> None:
    strata = [[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]]
    # every resample has four runs of each task: the mean is always exactly 0.5
    assert stats.stratified_bootstrap_ci(strata, stats.mean) == (0.5, 0.5)
    low, high = stats.bootstrap_ci([0.0] * 4 + [1.0] * 4, stats.mean)  # pooled: it varies
    assert low < 0.5 < high


def test_curve_band_brackets_the_mean() -> None:
    curves = np.array([[0.0, 0.2, 0.4], [0.2, 0.4, 0.8], [0.1, 0.3, np.nan]])
    centre, low, high = stats.curve_band(curves, seed=1)
    assert np.allclose(centre, [0.1, 0.3, 0.6])
    assert np.all(low <= centre) and np.all(centre <= high)
    same = stats.curve_band(np.ones((3, 4)))
    assert all(np.allclose(a, 1.0) for a in same)
