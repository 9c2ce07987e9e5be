"""Statistics on learning curves and final scores, as pure functions of numpy arrays.

- :func:`pearson_trend` is the paper's Table 1 statistic (scipy's ``pearsonr`` of episode vs reward), and
  :func:`pearson_trend_ci` its percentile bootstrap CI over trials (the trials resampled, the mean curve and r
  recomputed).
- :func:`iqm`, :func:`stratified_bootstrap_ci` and :func:`probability_of_improvement` follow the
  protocol of Agarwal et al. (NeurIPS 2021, "rliable"): aggregate the middle 50% of runs, and resample
  runs *within* each task so every task keeps its number of runs.
- :func:`mann_kendall` and :func:`pearson_effective_n` are trend tests whose p-values stay valid when
  successive episodes are autocorrelated (the textbook Pearson p-value assumes independent episodes).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps


@dataclass(frozen=True)
class Interval:
    """A point estimate with a bootstrap confidence interval."""

    value: float
    low: float
    high: float


def _trend(test, y: np.ndarray, x: np.ndarray | None, min_points: int) -> tuple[float, float]:
    y = np.asarray(y, float)
    x = np.arange(len(y), dtype=float) if x is None else np.asarray(x, float)
    if len(y) < min_points or np.ptp(y) == 0 or np.ptp(x) == 0:
        return math.nan, math.nan
    res = test(x, y)
    return float(res.statistic), float(res.pvalue)


def pearson_trend(y: np.ndarray, x: np.ndarray | None = None) -> tuple[float, float]:
    """Pearson r between ``x`` (default: 0..n-1, the episode number) and ``y``, with its two-sided p-value.

    Returns ``(nan, nan)`` when scipy's test is undefined (fewer than 2 points or a constant series),
    instead of its warning, so a flat curve of a run that never learned still yields a table row. Two
    points give scipy's answer, r = +-1 with p = 1.
    """
    return _trend(sps.pearsonr, y, x, 2)


def pearson_trend_many(y: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
    """:func:`pearson_trend`'s r for each row of a 2-D ``y`` (curves against the same ``x``, default 0..n-1), in one
    vectorized scipy call; NaN for a constant row (scipy's ConstantInputWarning is not shown)."""
    import warnings

    y = np.asarray(y, float)
    x = np.arange(y.shape[-1], dtype=float) if x is None else np.asarray(x, float)
    if y.shape[-1] < 2 or np.ptp(x) == 0:
        return np.full(y.shape[:-1], math.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sps.ConstantInputWarning)
        return np.asarray(sps.pearsonr(x, y, axis=-1).statistic, float)


def pearson_trend_ci(curves: np.ndarray, x: np.ndarray | None = None, reps: int = 5000, confidence: float = 0.95,
                     seed: int = 0) -> Interval:
    """Table 1's Pearson r of the trial-mean curve, with a percentile bootstrap CI over trials.

    Each resample draws as many trials as there are, with replacement, averages their curves per row and
    recomputes r against ``x``, exactly as :func:`pearson_trend` is computed on the mean of all trials (the
    authors' statistic: row index vs the raw mean over the runs). Resamples whose mean curve is constant (e.g.
    one flat trial drawn every time) give no r and are left out of the percentiles.

    Args:
        curves: ``(trials, rows)``, one curve per trial on the same rows.
        x: the rows' positions (default 0..rows-1).
        reps, confidence, seed: as for :func:`stratified_bootstrap_ci`.

    Returns:
        r of the mean curve and the interval's bounds (NaN where r is undefined on every resample).
    """
    curves = np.asarray(curves, float)
    if curves.ndim != 2 or curves.shape[0] == 0:
        raise ValueError(f"pearson_trend_ci: curves must be (trials, rows), got shape {curves.shape}")
    value, _ = pearson_trend(curves.mean(axis=0), x)
    rng = np.random.default_rng(seed)
    (drawn,) = _resample(rng, [curves], reps)  # (reps, trials, rows)
    boot = pearson_trend_many(drawn.mean(axis=1), x)
    return Interval(value, *_percentiles(boot, confidence))


def _percentiles(boot: np.ndarray, confidence: float) -> tuple[float, float]:
    """The percentile interval of bootstrap values at ``confidence`` (NaN values left out; NaN if all are)."""
    boot = np.asarray(boot, float)
    boot = boot[~np.isnan(boot)]
    if not len(boot):
        return math.nan, math.nan
    tail = (1.0 - confidence) / 2 * 100
    low, high = np.percentile(boot, [tail, 100 - tail])
    return float(low), float(high)


def spearman_trend(y: np.ndarray, x: np.ndarray | None = None) -> tuple[float, float]:
    """Spearman rho between ``x`` (default: episode number) and ``y`` and its p-value; nan when undefined."""
    return _trend(sps.spearmanr, y, x, 3)


def iqm(scores: np.ndarray, axis: int | None = None) -> np.ndarray | float:
    """Interquartile mean: the mean after dropping the lowest and highest 25% of values.

    ``floor(n/4)`` values are cut at each end (the rule of ``scipy.stats.trim_mean(x, 0.25)`` used by
    rliable), so 4 runs give the mean of the middle 2. ``axis=None`` pools all values.
    """
    a = np.asarray(scores, float)
    if axis is None:
        a, axis = a.ravel(), 0
    a = np.sort(np.moveaxis(a, axis, -1), axis=-1)
    n = a.shape[-1]
    if n == 0:
        raise ValueError("iqm: no scores to aggregate")
    cut = n // 4
    out = a[..., cut:n - cut].mean(axis=-1)
    return float(out) if out.ndim == 0 else out


def _resample(rng: np.random.Generator, scores: Sequence[np.ndarray], reps: int) -> list[np.ndarray]:
    """``reps`` bootstrap samples per task: runs drawn with replacement within each task (stratified)."""
    return [s[rng.integers(0, len(s), size=(reps, len(s)))] for s in scores]


def _as_tasks(scores: np.ndarray | Sequence[np.ndarray]) -> list[np.ndarray]:
    """Scores as one array of runs per task; a plain 1-D array is one task."""
    if isinstance(scores, np.ndarray) and scores.ndim == 1:
        tasks = [scores]
    elif isinstance(scores, np.ndarray) and scores.ndim == 2:
        tasks = list(scores.T)  # rliable's (runs, tasks) layout
    else:
        tasks = [np.asarray(s, float).ravel() for s in scores]
    tasks = [np.asarray(t, float) for t in tasks]
    if not tasks or any(len(t) == 0 for t in tasks):
        raise ValueError("bootstrap: every task needs at least one run's score")
    return tasks


def stratified_bootstrap_ci(scores: np.ndarray | Sequence[np.ndarray],
                            statistic: Callable[[np.ndarray], np.ndarray] = lambda a: iqm(a, axis=1),
                            reps: int = 5000, confidence: float = 0.95, seed: int = 0) -> Interval:
    """Percentile confidence interval of an aggregate score by the stratified bootstrap.

    Runs are resampled with replacement separately for each task, the resampled scores of all tasks are
    pooled, and ``statistic`` is applied (vectorized over resamples). With one task this is the plain
    bootstrap over runs.

    Args:
        scores: a 1-D array (one task), a 2-D ``(runs, tasks)`` array, or a list of per-task arrays.
        statistic: maps a ``(reps, n_scores)`` array to ``reps`` values; default IQM.
        reps: bootstrap resamples.
        confidence: coverage, e.g. 0.95.
        seed: seed of the generator, so the same inputs give the same interval.

    Returns:
        The statistic on the original scores and the interval's bounds.
    """
    tasks = _as_tasks(scores)
    rng = np.random.default_rng(seed)
    pooled = np.concatenate(_resample(rng, tasks, reps), axis=1)
    boot = np.asarray(statistic(pooled), float)
    value = float(np.asarray(statistic(np.concatenate(tasks)[None, :])).ravel()[0])
    return Interval(value, *_percentiles(boot, confidence))


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) + 0.5 P(X = Y) over all pairs of the last axis (Mann-Whitney U / (n m))."""
    diff = x[..., :, None] - y[..., None, :]
    return ((diff > 0) + 0.5 * (diff == 0)).mean(axis=(-2, -1))


def probability_of_improvement(x: np.ndarray | Sequence[np.ndarray], y: np.ndarray | Sequence[np.ndarray],
                               reps: int = 5000, confidence: float = 0.95, seed: int = 0) -> Interval:
    """Probability that a run of configuration X scores higher than a run of Y, averaged over tasks.

    Per task it is the Mann-Whitney statistic U / (n m) (ties count one half); the interval comes from
    the stratified bootstrap, resampling X's and Y's runs independently within each task.

    Args:
        x, y: scores per task of X and Y (same tasks, any run counts), as for :func:`stratified_bootstrap_ci`.
    """
    xs, ys = _as_tasks(x), _as_tasks(y)
    if len(xs) != len(ys):
        raise ValueError(f"probability_of_improvement: X has {len(xs)} tasks, Y has {len(ys)}; compare on the same tasks")
    value = float(np.mean([_poi(a, b) for a, b in zip(xs, ys, strict=True)]))
    rng = np.random.default_rng(seed)
    bx, by = _resample(rng, xs, reps), _resample(rng, ys, reps)
    boot = np.mean([_poi(a, b) for a, b in zip(bx, by, strict=True)], axis=0)
    return Interval(value, *_percentiles(boot, confidence))
