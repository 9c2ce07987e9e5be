"""Statistics of ``avlib bench transfer``'s episodes: paired returns in avlib and the real VISTA.

Per run and synthesis convention, over the evaluation episodes driven in both simulators: the mean return in
each with a bootstrap CI, the mean paired difference (VISTA - avlib, per episode) with its CI, and the share
of episodes that end for the same reason in both; pooled over runs per convention. CIs are percentile bootstraps
of the mean over episodes (:func:`avlib.analysis.stats.stratified_bootstrap_ci`) with the analysis defaults
(:class:`avlib.analysis.config.AnalysisConfig`: 5000 resamples, 95 %, seed 0), so they are deterministic. The
benchmark (:mod:`avlib.bench.transfer_summary`) writes them; the paper README (:mod:`avlib.analysis.readme`)
summarizes them.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from avlib.analysis.config import AnalysisConfig
from avlib.analysis.stats import Interval, stratified_bootstrap_ci
from avlib.columns import REAL_SIMULATOR

SUMMARY_COLUMNS = ["run", "synthesis", "episodes", "avlib_return", "avlib_low", "avlib_high", "vista_return",
                   "vista_low", "vista_high", "difference", "difference_low", "difference_high", "terminal_agreement",
                   "avlib_steps", "vista_steps", "avlib_lateral_m", "vista_lateral_m"]
"""``summary.csv``: ``<what>`` with ``<what>_low`` / ``_high`` its CI; ``difference`` is VISTA - avlib;
``terminal_agreement`` the share of episodes with the same terminal cause; steps and |lateral| are means."""
def paired(episodes: pd.DataFrame) -> pd.DataFrame:
    """avlib's rows joined with the real VISTA's row of the same run and episode (``_vista`` suffix)."""
    ours = episodes[episodes["simulator"] != REAL_SIMULATOR]
    real = episodes[episodes["simulator"] == REAL_SIMULATOR]
    return ours.merge(real, on=["run", "episode"], how="inner", suffixes=("", "_vista"))


def summary_table(episodes: pd.DataFrame) -> pd.DataFrame:
    """Rows of :data:`SUMMARY_COLUMNS`, one per run and convention (in the order of ``episodes``)."""
    cfg = AnalysisConfig()
    rows = []
    for (run, synthesis), pair in paired(episodes).groupby(["run", "synthesis"], sort=False):
        ours, theirs = pair["return"].to_numpy(float), pair["return_vista"].to_numpy(float)
        row = {"run": run, "synthesis": synthesis, "episodes": len(pair)}
        for name, values in (("avlib", ours), ("vista", theirs), ("difference", theirs - ours)):
            ci = _mean_ci(values, cfg)
            row.update({f"{name}_return" if name != "difference" else name: ci.value, f"{name}_low": ci.low,
                        f"{name}_high": ci.high})
        row["terminal_agreement"] = float((pair["terminal"] == pair["terminal_vista"]).mean())
        row.update({"avlib_steps": float(pair["steps"].mean()), "vista_steps": float(pair["steps_vista"].mean()),
                    "avlib_lateral_m": float(pair["lateral_abs_mean_m"].mean()),
                    "vista_lateral_m": float(pair["lateral_abs_mean_m_vista"].mean())})
        rows.append(row)
    return pd.DataFrame(rows, columns=SUMMARY_COLUMNS)


POOLED_COLUMNS = ["synthesis", "policies", "episodes", "avlib_return", "vista_return", "difference", "difference_low",
                  "difference_high", "policies_difference_contains_0", "terminal_agreement", "rank_correlation"]
""":func:`pooled_transfer`: per convention, over every policy's episodes."""


def pooled_transfer(episodes: pd.DataFrame) -> pd.DataFrame:
    """Per synthesis convention, all policies together: mean returns, the mean paired difference (VISTA - avlib)
    with a bootstrap CI stratified by policy, how many policies' own difference CIs contain 0, the share of
    episodes with the same terminal cause, and Spearman's rank correlation of the per-policy mean returns in the
    two simulators (do the policies rank alike?)."""
    from scipy import stats as sps

    cfg = AnalysisConfig()
    per_policy = summary_table(episodes)
    rows = []
    for synthesis, pair in paired(episodes).groupby("synthesis", sort=False):
        diffs = [g["return_vista"].to_numpy(float) - g["return"].to_numpy(float) for _, g in pair.groupby("run")]
        ci = stratified_bootstrap_ci(diffs, statistic=lambda a: a.mean(axis=1), reps=cfg.bootstrap_reps,
                                     confidence=cfg.confidence, seed=cfg.bootstrap_seed)
        mine = per_policy[per_policy["synthesis"] == synthesis]
        rho = sps.spearmanr(mine["avlib_return"], mine["vista_return"]).statistic if len(mine) > 2 else float("nan")
        rows.append({"synthesis": synthesis, "policies": len(mine), "episodes": len(pair),
                     "avlib_return": float(pair["return"].mean()), "vista_return": float(pair["return_vista"].mean()),
                     "difference": ci.value, "difference_low": ci.low, "difference_high": ci.high,
                     "policies_difference_contains_0": int(((mine["difference_low"] <= 0)
                                                            & (mine["difference_high"] >= 0)).sum()),
                     "terminal_agreement": float((pair["terminal"] == pair["terminal_vista"]).mean()),
                     "rank_correlation": float(rho)})
    return pd.DataFrame(rows, columns=POOLED_COLUMNS)


def _mean_ci(values: np.ndarray, cfg: AnalysisConfig) -> Interval:
    return stratified_bootstrap_ci(values, statistic=lambda a: a.mean(axis=1), reps=cfg.bootstrap_reps,
                                   confidence=cfg.confidence, seed=cfg.bootstrap_seed)
