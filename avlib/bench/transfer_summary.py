"""The summary files of ``avlib bench transfer``: the paired statistics (:mod:`avlib.analysis.transfer`) as
``summary.csv``, ``summary.md`` and a figure of the returns in both simulators."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from avlib.analysis.config import AnalysisConfig
from avlib.analysis.tables import fmt_num, markdown
from avlib.analysis.transfer import paired, summary_table
from avlib.columns import TRANSFER_FILES
from avlib.io import atomic_open, write_text
from avlib.plots import save_figure

CONVENTION_COLORS = {"vista": "#1f77b4", "exact": "#ff7f0e"}
"""One colour per synthesis convention in the figure."""
RUN_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def markdown_table(summary: pd.DataFrame) -> str:
    """``summary.md``: the table with each estimate and its CI in one cell."""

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

    summary = summary_table(episodes)
    table = markdown_table(summary)
    files = [out / TRANSFER_FILES["summary"], out / TRANSFER_FILES["table"]]
    with atomic_open(files[0], "w") as fh:
        summary.to_csv(fh, index=False)
    write_text(files[1], table)
    files += figure(episodes, out / TRANSFER_FILES["figure"])
    print(table, end="")
    print(f"wrote {', '.join(str(f) for f in [out / TRANSFER_FILES['episodes'], *files])}")
    return files
