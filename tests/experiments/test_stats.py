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


def test_iqm_is_rliables_trimmed_mean() -> None:
    # scipy.stats.trim_mean(x, 0.25): int(n / 4) scores cut from each end
    assert stats.iqm([0.0, 0.0, 0.997, 0.988, 0.0]) == pytest.approx(0.988 / 3)  # middle three
    assert stats.iqm([1, 2, 10]) == pytest.approx(13 / 3)  # 3 seeds: nothing cut, plain mean
    assert stats.iqm([5]) == pytest.approx(5.0)
    assert stats.iqm([1, 3]) == pytest.approx(2.0)
    assert stats.iqm(range(10)) == pytest.approx(np.mean([2, 3, 4, 5, 6, 7]))  # 10: middle six
    assert stats.iqm([9, 0, 7, 1, 100, 3, 2]) == pytest.approx(np.mean([1, 2, 3, 7, 9]))
    assert stats.trim_mean(range(20), 0.1) == pytest.approx(9.5)  # scipy's own example
    assert stats.trim_mean([0, 1, 2, 3, 100], 0.0) == pytest.approx(21.2)
    assert np.isnan(stats.iqm([]))
    with pytest.raises(ValueError, match="proportion"):
        stats.trim_mean([1, 2], 0.5)


def test_fractional_iqm_interpolates_for_few_seeds() -> None:
    assert stats.iqm_fractional([5]) == pytest.approx(5.0)
    assert stats.iqm_fractional([1, 3]) == pytest.approx(2.0)
    # three seeds: the outer two count for a quarter of a seed each, (x1 + 4 x2 + x3) / 6
    assert stats.iqm_fractional([1, 2, 10]) == pytest.approx((1 + 8 + 10) / 6)
    # five seeds: 0.3 x2 + 0.4 x3 + 0.3 x4, not the middle three's mean
    assert stats.iqm_fractional([0.0, 0.0, 0.997, 0.988, 0.0]) == pytest.approx(0.3 * 0.988)
    assert stats.iqm_fractional(range(1, 9)) == pytest.approx(stats.iqm(range(1, 9)))  # n % 4 == 0
    assert np.isnan(stats.iqm_fractional([]))


def test_iqm_along_an_axis() -> None:
    scores = np.array([[1, 2, 3, 4], [10, 20, 30, 40]], dtype=float)
    assert np.allclose(stats.iqm(scores, axis=1), [2.5, 25.0])
    five = np.array([[0, 1, 2, 3, 100], [5, 5, 5, 5, 50]], dtype=float)
    assert np.allclose(stats.iqm(five, axis=1), [2.0, 5.0])
    assert np.allclose(stats.iqm(five.T, axis=0), [2.0, 5.0])
    assert np.allclose(stats.iqm_fractional(five, axis=1), [2.0, 5.0])


def test_seed_sets() -> None:
    assert stats.seed_set([0, 1, 2, 3, 4]) == "selection"
    assert stats.seed_set([5, 6, 14]) == "held-out"
    assert stats.seed_set([0, 4, 5, 9]) == "pooled"
    assert stats.seed_set([None, 7]) == "pooled"  # an unrecorded seed counts as selection


def test_performance_profile_and_its_band() -> None:
    scores = [0.0, 0.0, 0.5, 1.0]
    tau = [0.0, 0.25, 0.5, 0.99]
    assert np.allclose(stats.performance_profile(scores, tau), [0.5, 0.5, 0.25, 0.25])
    assert np.all(np.isnan(stats.performance_profile([np.nan], tau)))
    profile, low, high = stats.performance_profile_band([scores], tau, seed=2)
    assert np.allclose(profile, [0.5, 0.5, 0.25, 0.25])
    assert np.all(low <= profile) and np.all(profile <= high)
    assert np.all(high - low > 0)  # a mixed set of runs has a band
    # one stratum that always solves and one that never does: every resample keeps both whole
    profile, low, high = stats.performance_profile_band([[1.0, 1.0], [0.0, 0.0]], tau)
    assert np.allclose(low, 0.5) and np.allclose(high, 0.5) and np.allclose(profile, 0.5)
    assert stats.performance_profile_band([[1.0, 1.0], [0.0, 0.0]], tau, seed=1)[0].shape == (4,)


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


def test_the_verdict_of_a_probability_of_improvement() -> None:
    """The plan's test: an interval above 0.5 is 'higher', below it 'lower'; one that touches
    or holds 0.5 decides nothing."""
    assert stats.verdict([0.51, 1.0]) == "higher"
    assert stats.verdict((0.0, 0.49)) == "lower"
    for undecided in ([0.5, 0.9], [0.1, 0.5], [0.2, 0.8], [0.5, 0.5]):
        assert stats.verdict(undecided) == "inconclusive", undecided
