"""Statistics over seeds, after Agarwal et al. 2021 ("Deep RL at the edge of the statistical
precipice", the rliable library): the interquartile mean, stratified bootstrap intervals and
performance profiles.

* **IQM** (:func:`iqm`, the report's default): rliable's, ``scipy.stats.trim_mean(x, 0.25)``:
  ``floor(n / 4)`` scores cut from each end of the sorted scores, the rest averaged (for 5 runs
  the mean of the middle three, for 1-3 runs the plain mean, for 10 runs the middle six).
* **Fractional IQM** (:func:`iqm_fractional`, printed beside it): the mean of the empirical
  distribution between its 25% and 75% quantiles, each of ``n`` sorted scores holding mass
  ``1/n``, so a score straddling a quartile counts with the fraction inside: for ``n``
  divisible by 4 the same as :func:`iqm`, for 3 seeds ``(x1 + 4 x2 + x3) / 6``, for 5 seeds
  ``0.3 x2 + 0.4 x3 + 0.3 x4``. Reports before 2026-12-23 gave this one as their IQM.
* **Stratified bootstrap**: runs are resampled with replacement within each stratum (a task),
  each stratum keeping its size, and the statistic is computed on the union; the 95% interval is
  the 2.5% and 97.5% percentiles of the resampled statistics (seeded: the same numbers give the
  same interval). With one stratum it is the ordinary bootstrap over seeds.
* **Performance profile** (:func:`performance_profile`): the fraction of runs whose score
  exceeds each threshold τ, with a stratified-bootstrap band; it shows the bimodality (runs
  that solve a task and runs that never start) that one IQM hides.
* **Seed sets** (:func:`seed_set`): seeds below :data:`HELD_OUT_FROM` chose the project's
  defaults (selection seeds); seeds from it on are held-out confirmation seeds
  (the `confirm` study, docs/results/confirm/PLAN.md); a table of both is pooled.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

RESAMPLES = 2000
"""Bootstrap resamples of the report."""


HELD_OUT_FROM = 5
"""The first held-out seed: seeds 0-4 chose the defaults (selection), 5 and up confirm them."""


def trim_mean(scores: ArrayLike, proportion: float, axis: int = -1) -> NDArray[np.float64] | float:
    """``scipy.stats.trim_mean``: the mean after cutting ``int(proportion * n)`` of the sorted
    scores from each end along ``axis`` (NaN if empty).

    Raises:
        ValueError: ``proportion`` is not in [0, 0.5).
    """
    if not 0.0 <= proportion < 0.5:
        raise ValueError(f"proportion must be in [0, 0.5), got {proportion}")
    x = np.sort(np.asarray(scores, dtype=float), axis=axis)
    n = x.shape[axis]
    if n == 0:
        return float("nan")
    cut = int(proportion * n)
    value = np.take(x, np.arange(cut, n - cut), axis=axis).mean(axis=axis)
    return float(value) if np.ndim(value) == 0 else value


def iqm(scores: ArrayLike, axis: int = -1) -> NDArray[np.float64] | float:
    """Interquartile mean along ``axis`` as rliable computes it: the 25%-trimmed mean (NaN if
    empty)."""
    return trim_mean(scores, 0.25, axis=axis)


def iqm_fractional(scores: ArrayLike, axis: int = -1) -> NDArray[np.float64] | float:
    """Interquartile mean along ``axis`` with fractional weights at the quartiles (NaN if
    empty)."""
    x = np.sort(np.asarray(scores, dtype=float), axis=axis)
    n = x.shape[axis]
    if n == 0:
        return float("nan")
    edges = np.arange(n + 1) / n
    weights = np.clip(np.minimum(edges[1:], 0.75) - np.maximum(edges[:-1], 0.25), 0.0, None)
    shape = [1] * x.ndim
    shape[axis] = n
    value = (x * weights.reshape(shape)).sum(axis=axis) / 0.5
    return float(value) if np.ndim(value) == 0 else value


def seed_set(seeds: Sequence[int | None]) -> str:
    """Which seeds a table holds: ``selection`` (all below :data:`HELD_OUT_FROM`), ``held-out``
    (all from it on) or ``pooled`` (both); a seed not recorded counts as a selection seed."""
    held_out = {int(s) >= HELD_OUT_FROM for s in seeds if s is not None}
    held_out |= {False for s in seeds if s is None}
    if held_out == {True}:
        return "held-out"
    return "pooled" if held_out == {True, False} else "selection"


def verdict(ci: Sequence[float]) -> str:
    """The test of a probability of improvement P(X > Y) (docs/results/confirm/PLAN.md):
    ``higher`` where its 95% interval lies above 0.5, ``lower`` where it lies below, else
    ``inconclusive`` (an interval that touches 0.5 decides nothing).

    Example:
        >>> verdict([0.52, 0.9]), verdict([0.0, 0.48]), verdict([0.5, 0.9])
        ('higher', 'lower', 'inconclusive')
    """
    low, high = float(ci[0]), float(ci[1])
    if low > 0.5:
        return "higher"
    return "lower" if high < 0.5 else "inconclusive"


def mean(scores: ArrayLike, axis: int = -1) -> NDArray[np.float64] | float:
    """Plain mean (same signature as :func:`iqm`)."""
    value = np.asarray(scores, dtype=float).mean(axis=axis)
    return float(value) if np.ndim(value) == 0 else value


Statistic = Callable[..., "NDArray[np.float64] | float"]


def stratified_bootstrap_ci(
    strata: Sequence[ArrayLike],
    statistic: Statistic = iqm,
    *,
    resamples: int = RESAMPLES,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over the union of ``strata``.

    Args:
        strata: One 1-D array of per-run scores per stratum (e.g. per task); NaNs are dropped.
        statistic: A function of an array and ``axis`` (``iqm``, ``mean``).
        resamples: Bootstrap resamples.
        confidence: Coverage of the interval.
        seed: Seed of the resampling.

    Returns:
        (low, high); (nan, nan) when there is no score.
    """
    groups = [g[~np.isnan(g)] for g in (np.asarray(s, dtype=float).ravel() for s in strata)]
    groups = [g for g in groups if g.size]
    if not groups:
        return float("nan"), float("nan")
    rng = np.random.default_rng(seed)
    samples = np.concatenate(
        [g[rng.integers(0, g.size, size=(resamples, g.size))] for g in groups], axis=1
    )
    values = np.asarray(statistic(samples, axis=1), dtype=float)
    alpha = (1.0 - confidence) / 2
    low, high = np.percentile(values, [100 * alpha, 100 * (1 - alpha)])
    return float(low), float(high)


def bootstrap_ci(
    scores: ArrayLike,
    statistic: Statistic = iqm,
    *,
    resamples: int = RESAMPLES,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Bootstrap interval over one set of seeds (a single stratum)."""
    return stratified_bootstrap_ci(
        [scores], statistic, resamples=resamples, confidence=confidence, seed=seed
    )


def curve_band(
    curves: ArrayLike, *, resamples: int = RESAMPLES, confidence: float = 0.95, seed: int = 0
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Mean over seeds of ``curves`` (seeds x points) and a bootstrap band of that mean.

    Seeds are resampled as a whole (one draw per resample for every point), NaNs ignored.

    Returns:
        (mean, low, high), each of length ``points``.
    """
    y = np.asarray(curves, dtype=float)
    if y.ndim != 2 or y.shape[0] == 0:
        raise ValueError("curves must be a non-empty (seeds, points) array")
    n, points = y.shape
    rng = np.random.default_rng(seed)
    index = rng.integers(0, n, size=(resamples, n))
    alpha = (1.0 - confidence) / 2
    low = np.empty(points)
    high = np.empty(points)
    chunk = max(1, 4_000_000 // max(1, resamples * n))  # bound the (resamples, n, chunk) array
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns
        centre = np.nanmean(y, axis=0)
        for start in range(0, points, chunk):
            boot = np.nanmean(y[:, start : start + chunk][index], axis=1)
            low[start : start + chunk], high[start : start + chunk] = np.nanpercentile(
                boot, [100 * alpha, 100 * (1 - alpha)], axis=0
            )
    return centre, low, high


def probability_of_improvement(x: ArrayLike, y: ArrayLike) -> float:
    """P(X > Y) for a random run of X against a random run of Y, ties counting half (the
    Mann-Whitney U statistic over ``len(x) * len(y)``; Agarwal et al. 2021). NaNs are dropped;
    NaN when either side is empty."""
    a = np.asarray(x, dtype=float).ravel()
    b = np.asarray(y, dtype=float).ravel()
    a, b = a[~np.isnan(a)], b[~np.isnan(b)]
    if not a.size or not b.size:
        return float("nan")
    greater = (a[:, None] > b[None, :]).mean()
    ties = (a[:, None] == b[None, :]).mean()
    return float(greater + 0.5 * ties)


def probability_of_improvement_ci(
    strata: Sequence[tuple[ArrayLike, ArrayLike]],
    *,
    resamples: int = RESAMPLES,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """The probability of improvement averaged over strata (tasks) and its percentile bootstrap
    interval: each resample draws the runs of X and of Y with replacement within each stratum.

    Args:
        strata: ``(x_scores, y_scores)`` per stratum.

    Returns:
        (estimate, low, high); NaNs when no stratum has runs on both sides.
    """
    pairs = []
    for x, y in strata:
        a = np.asarray(x, dtype=float).ravel()
        b = np.asarray(y, dtype=float).ravel()
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        if a.size and b.size:
            pairs.append((a, b))
    if not pairs:
        return float("nan"), float("nan"), float("nan")
    estimate = float(np.mean([probability_of_improvement(a, b) for a, b in pairs]))
    rng = np.random.default_rng(seed)
    values = np.zeros(resamples)
    for a, b in pairs:
        ra = a[rng.integers(0, a.size, size=(resamples, a.size))]
        rb = b[rng.integers(0, b.size, size=(resamples, b.size))]
        greater = (ra[:, :, None] > rb[:, None, :]).mean(axis=(1, 2))
        ties = (ra[:, :, None] == rb[:, None, :]).mean(axis=(1, 2))
        values += (greater + 0.5 * ties) / len(pairs)
    alpha = (1.0 - confidence) / 2
    low, high = np.percentile(values, [100 * alpha, 100 * (1 - alpha)])
    return estimate, float(low), float(high)


def performance_profile(scores: ArrayLike, thresholds: ArrayLike) -> NDArray[np.float64]:
    """The fraction of runs whose score exceeds each threshold (NaNs dropped; NaN if none)."""
    x = np.asarray(scores, dtype=float).ravel()
    x = x[~np.isnan(x)]
    tau = np.asarray(thresholds, dtype=float).ravel()
    if not x.size:
        return np.full(tau.shape, np.nan)
    return np.asarray((x[None, :] > tau[:, None]).mean(axis=1), dtype=float)


def performance_profile_band(
    strata: Sequence[ArrayLike],
    thresholds: ArrayLike,
    *,
    resamples: int = RESAMPLES,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The performance profile of the union of ``strata`` and its stratified-bootstrap band.

    Args:
        strata: One 1-D array of per-run scores per stratum (e.g. per task); NaNs are dropped.
        thresholds: The thresholds τ.
        resamples: Bootstrap resamples.
        confidence: Coverage of the band.
        seed: Seed of the resampling.

    Returns:
        (profile, low, high), each of the thresholds' length; NaNs when there is no score.
    """
    tau = np.asarray(thresholds, dtype=float).ravel()
    groups = [g[~np.isnan(g)] for g in (np.asarray(s, dtype=float).ravel() for s in strata)]
    groups = [g for g in groups if g.size]
    if not groups:
        nan = np.full(tau.shape, np.nan)
        return nan, nan.copy(), nan.copy()
    profile = performance_profile(np.concatenate(groups), tau)
    rng = np.random.default_rng(seed)
    draws = [g[rng.integers(0, g.size, size=(resamples, g.size))] for g in groups]
    samples = np.concatenate(draws, axis=1)
    boot = (samples[:, :, None] > tau[None, None, :]).mean(axis=1)
    alpha = (1.0 - confidence) / 2
    low, high = np.percentile(boot, [100 * alpha, 100 * (1 - alpha)], axis=0)
    return profile, np.asarray(low, dtype=float), np.asarray(high, dtype=float)
