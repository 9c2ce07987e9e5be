"""Trend tests that respect autocorrelation, rolling means and convergence of learning curves.

Successive evaluation episodes share almost the same policy, so their rewards are positively
autocorrelated and the textbook p-value of Pearson's r (Table 1 of the paper) is too small. Two
corrections are computed side by side:

- **Mann-Kendall with the Hamed-Rao (1998) variance correction** (the primary test): the variance of the
  Kendall statistic S is inflated by ``1 + 2/(n(n-1)(n-2)) * sum_k (n-k)(n-k-1)(n-k-2) rho_k`` where
  ``rho_k`` is the lag-k autocorrelation of the ranks of the Sen-slope-detrended series, keeping only the
  lags significant at 5% (Anderson's bounds). It is rank-based, so spikes do not dominate it. The factor
  is floored at 1 (the correction only ever widens the null distribution).
- **Pearson with an effective sample size** (as Santer et al. 2000 do for trends of autocorrelated series):
  ``n_eff = n (1 - rho_1) / (1 + rho_1)`` from the lag-1 autocorrelation of the residuals of the linear
  fit (positive rho_1 only), and a t-test on ``n_eff - 2`` degrees of freedom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps


@dataclass(frozen=True)
class MannKendall:
    """Result of :func:`mann_kendall`."""

    s: float
    """Kendall's S: number of increasing minus decreasing pairs."""
    tau: float
    """Kendall's tau-a, S / (n(n-1)/2), in [-1, 1]."""
    p_naive: float
    """Two-sided p-value assuming independent episodes."""
    p: float
    """Two-sided p-value with the Hamed-Rao autocorrelation correction."""
    correction: float
    """Variance inflation factor n/n*; 1 means no autocorrelation was found."""
    sen_slope: float
    """Median pairwise slope (reward per episode), robust to spikes."""


def rolling_mean(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean over the last ``window`` values (fewer at the start, so no value is dropped)."""
    y = np.asarray(y, float)
    csum = np.concatenate([[0.0], np.cumsum(y)])
    idx = np.arange(1, len(y) + 1)
    lo = np.maximum(idx - window, 0)
    return (csum[idx] - csum[lo]) / (idx - lo)


def convergence_episode(y: np.ndarray, episodes: np.ndarray, bar: float, window: int) -> int | None:
    """First episode from which the rolling mean stays at or above ``bar`` to the end; None if never.

    The paper calls a run converged when it "consistently scores a cumulative reward of 100 or higher";
    "consistently" is read as: the trailing rolling mean never falls below the bar again.
    """
    roll = rolling_mean(y, window)
    if len(roll) == 0 or roll[-1] < bar:
        return None
    below = np.flatnonzero(roll < bar)
    first = 0 if len(below) == 0 else int(below[-1]) + 1
    return int(np.asarray(episodes)[first])


def sen_slope(y: np.ndarray) -> float:
    """Theil-Sen slope of ``y`` against its index: the median of all pairwise slopes."""
    y = np.asarray(y, float)
    i, j = np.triu_indices(len(y), k=1)
    return float(np.median((y[j] - y[i]) / (j - i))) if len(i) else math.nan


def _acf(x: np.ndarray) -> np.ndarray:
    """Sample autocorrelation at lags 0..n-1 (biased estimator, as in Hamed and Rao)."""
    x = np.asarray(x, float) - np.mean(x)
    denom = float(np.dot(x, x))
    if denom == 0:
        return np.zeros(len(x))
    return np.correlate(x, x, mode="full")[len(x) - 1:] / denom


def mann_kendall(y: np.ndarray, alpha_lags: float = 0.05) -> MannKendall:
    """Mann-Kendall trend test of ``y`` against episode order, with the Hamed-Rao correction.

    Args:
        y: the curve (e.g. trial-averaged eval return per episode).
        alpha_lags: significance level at which a rank autocorrelation enters the correction.
    """
    y = np.asarray(y, float)
    n = len(y)
    if n < 3 or np.ptp(y) == 0:
        return MannKendall(0.0, math.nan, math.nan, math.nan, 1.0, 0.0 if n >= 2 else math.nan)
    i, j = np.triu_indices(n, k=1)
    s = float(np.sign(y[j] - y[i]).sum())
    _, ties = np.unique(y, return_counts=True)
    var0 = (n * (n - 1) * (2 * n + 5) - np.sum(ties * (ties - 1) * (2 * ties + 5))) / 18.0
    slope = sen_slope(y)
    ranks = sps.rankdata(y - slope * np.arange(n))
    k = np.arange(1, n - 2)  # lags n-2 and n-1 have zero weight
    rho = _acf(ranks)[1:n - 2]
    z = sps.norm.ppf(1 - alpha_lags / 2)
    bound = z * np.sqrt(np.maximum(n - k - 1, 0)) / (n - k)
    centre = -1.0 / (n - k)
    significant = np.abs(rho - centre) > bound
    weights = (n - k) * (n - k - 1) * (n - k - 2)
    factor = 1 + 2.0 / (n * (n - 1) * (n - 2)) * float(np.sum(weights * rho * significant))
    # Floored at 1: with ~250 lags some are "significant" by chance, and a chance negative one would make
    # the corrected p-value smaller than the independent-episode one; the correction may only widen it.
    factor = max(factor, 1.0)
    return MannKendall(s, s / (n * (n - 1) / 2), _mk_p(s, var0), _mk_p(s, var0 * factor), factor, slope)


def _mk_p(s: float, var: float) -> float:
    """Two-sided normal p-value of S with the continuity correction."""
    if var <= 0:
        return math.nan
    zs = (s - np.sign(s)) / math.sqrt(var)
    return float(2 * sps.norm.sf(abs(zs)))


def pearson_effective_n(y: np.ndarray, x: np.ndarray | None = None) -> tuple[float, float, float]:
    """Pearson r with a p-value from the effective sample size of autocorrelated residuals.

    Returns:
        ``(r, p, n_eff)``; nan where undefined (fewer than 3 points, constant series).
    """
    y = np.asarray(y, float)
    n = len(y)
    x = np.arange(n, dtype=float) if x is None else np.asarray(x, float)
    if n < 3 or np.ptp(y) == 0 or np.ptp(x) == 0:
        return math.nan, math.nan, math.nan
    r = float(np.corrcoef(x, y)[0, 1])
    slope, intercept = np.polyfit(x, y, 1)
    resid = y - (slope * x + intercept)
    rho1 = float(_acf(resid)[1]) if np.ptp(resid) > 0 else 0.0
    n_eff = n * (1 - rho1) / (1 + rho1) if rho1 > 0 else float(n)
    n_eff = float(min(max(n_eff, 3.0), n))
    if abs(r) >= 1.0:
        return r, 0.0, n_eff
    t = r * math.sqrt((n_eff - 2) / (1 - r * r))
    return r, float(2 * sps.t.sf(abs(t), df=n_eff - 2)), n_eff
