"""The summary of ``avlib bench transfer``: paired returns in avlib and the real VISTA, as a table and a figure.

Per run and synthesis convention, over the evaluation episodes driven in both simulators: the mean return in
each with a bootstrap CI, the mean paired difference (VISTA - avlib, per episode) with its CI, and the share
of episodes that end for the same reason in both. CIs are percentile bootstraps of the mean over episodes
(:func:`avlib.analysis.stats.stratified_bootstrap_ci` with one task) with the analysis defaults
(:class:`avlib.analysis.config.AnalysisConfig`: 5000 resamples, 95 %, seed 0), so they are deterministic.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from avlib.bench.transfer import FILES, REAL

SUMMARY_COLUMNS = ["run", "synthesis", "episodes", "avlib_return", "avlib_low", "avlib_high", "vista_return",
                   "vista_low", "vista_high", "difference", "difference_low", "difference_high", "terminal_agreement",
                   "avlib_steps", "vista_steps", "avlib_lateral_m", "vista_lateral_m"]
"""``summary.csv``: ``<what>`` with ``<what>_low`` / ``_high`` its CI; ``difference`` is VISTA - avlib;
``terminal_agreement`` the share of episodes with the same terminal cause; steps and |lateral| are means."""
CONVENTION_COLORS = {"vista": "#1f77b4", "exact": "#ff7f0e"}
"""One colour per synthesis convention in the figure."""
RUN_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def paired(episodes: pd.DataFrame) -> pd.DataFrame:
    """avlib's rows joined with the real VISTA's row of the same run and episode (``_vista`` suffix)."""
    ours = episodes[episodes["simulator"] != REAL]
    real = episodes[episodes["simulator"] == REAL]
    return ours.merge(real, on=["run", "episode"], how="inner", suffixes=("", "_vista"))


def summary_table(episodes: pd.DataFrame) -> pd.DataFrame:
    """Rows of :data:`SUMMARY_COLUMNS`, one per run and convention (in the order of ``episodes``)."""
    from avlib.analysis.config import AnalysisConfig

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
""":func:`pooled`: per convention, over every policy's episodes."""


def pooled(episodes: pd.DataFrame) -> pd.DataFrame:
    """Per synthesis convention, all policies together: mean returns, the mean paired difference (VISTA - avlib)
    with a bootstrap CI stratified by policy, how many policies' own difference CIs contain 0, the share of
    episodes with the same terminal cause, and Spearman's rank correlation of the per-policy mean returns in the
    two simulators (do the policies rank alike?)."""
    from scipy import stats as sps

    from avlib.analysis.config import AnalysisConfig
    from avlib.analysis.stats import stratified_bootstrap_ci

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


def _mean_ci(values: np.ndarray, cfg):
    from avlib.analysis.stats import stratified_bootstrap_ci

    return stratified_bootstrap_ci(values, statistic=lambda a: a.mean(axis=1), reps=cfg.bootstrap_reps,
                                   confidence=cfg.confidence, seed=cfg.bootstrap_seed)


def markdown_table(summary: pd.DataFrame) -> str:
    """``summary.md``: the table with each estimate and its CI in one cell."""
    from avlib.analysis.config import AnalysisConfig
    from avlib.analysis.tables import fmt_num, markdown

    def with_ci(name: str, digits: int = 1) -> list[str]:
        value = summary[f"{name}_return" if name != "difference" else name]
        return [f"{fmt_num(v, digits)} ({fmt_num(lo, digits)} to {fmt_num(hi, digits)})"
                for v, lo, hi in zip(value, summary[f"{name}_low"], summary[f"{name}_high"], strict=True)]

    shown = summary.assign(avlib=with_ci("avlib"), vista=with_ci("vista"), diff=with_ci("difference", 2),
                           agree=[f"{a:.0%}" for a in summary["terminal_agreement"]],
                           steps=[f"{a:.0f} / {b:.0f}" for a, b in zip(summary["avlib_steps"], summary["vista_steps"],
                                                                       strict=True)],
                           lateral=[f"{a:.2f} / {b:.2f}" for a, b in zip(summary["avlib_lateral_m"],
                                                                         summary["vista_lateral_m"], strict=True)])
    text = str
    columns = [("run", "run", text), ("synthesis", "avlib synthesis", text), ("episodes", "episodes", text),
               ("avlib", "avlib return", text), ("vista", "VISTA 2.0.6 return", text), ("diff", "VISTA - avlib", text),
               ("agree", "same terminal cause", text), ("steps", "steps avlib / VISTA", text),
               ("lateral", "mean abs lateral m avlib / VISTA", text)]
    confidence = AnalysisConfig().confidence
    return (f"Final policies, mean action, the same evaluation seeds in both simulators; means with {confidence:.0%} "
            "bootstrap CIs over episodes; the difference is per episode.\n\n" + markdown(shown, columns))


def figure(episodes: pd.DataFrame, stem: Path) -> list[Path]:
    """avlib's return against the real VISTA's, one point per episode (colour: convention, marker: run)."""
    from matplotlib.figure import Figure

    from avlib.plots import save_figure

    pair = paired(episodes)
    fig = Figure(figsize=(5.0, 4.6))
    ax = fig.add_subplot()
    runs, conventions = list(dict.fromkeys(pair["run"])), list(dict.fromkeys(pair["synthesis"]))
    for (run, synthesis), points in pair.groupby(["run", "synthesis"], sort=False):
        label = f"avlib {synthesis}" + (f", {run}" if len(runs) > 1 else "")
        size = 48 / (1 + conventions.index(synthesis))  # smaller on top, so coinciding points stay visible
        ax.scatter(points["return"], points["return_vista"], s=size, alpha=0.85, label=label,
                   color=CONVENTION_COLORS.get(synthesis, "0.4"), marker=RUN_MARKERS[runs.index(run) % len(RUN_MARKERS)])
    values = np.concatenate([pair["return"].to_numpy(float), pair["return_vista"].to_numpy(float)])
    low, high = (float(values.min()), float(values.max())) if values.size else (0.0, 1.0)
    pad = 0.05 * max(high - low, 1.0)
    ax.plot([low - pad, high + pad], [low - pad, high + pad], color="0.5", linestyle="--", linewidth=1, label="identity")
    ax.set_xlabel("return in avlib's env")
    ax.set_ylabel("return in the real VISTA 2.0.6")
    ax.set_title("Same policy, same seeds: avlib vs VISTA", fontsize=10)
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, stem)


def write_results(episodes: pd.DataFrame, out: Path) -> list[Path]:
    """Write ``summary.csv``, ``summary.md`` and the figure into ``out``; print the table; return the files."""
    from avlib.io import atomic_open, write_text

    summary = summary_table(episodes)
    table = markdown_table(summary)
    files = [out / FILES["summary"], out / FILES["table"]]
    with atomic_open(files[0], "w") as fh:
        summary.to_csv(fh, index=False)
    write_text(files[1], table)
    files += figure(episodes, out / FILES["figure"])
    print(table, end="")
    print(f"wrote {', '.join(str(f) for f in [out / FILES['episodes'], *files])}")
    return files
