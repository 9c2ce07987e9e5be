"""The paper's figures: learning curves of the evaluation reward over training episodes.

Each figure shows, per configuration, the mean over trials (thin line), the spread over trials (band:
min-max range, or mean +- one standard deviation) and the trailing rolling mean of the mean (bold), with
the suite's convergence bar (dashed) and, when given, the mean return of each baseline policy of the suite
(zero action dotted grey, scripted driver dash-dot black). Figures are drawn on a bare
:class:`matplotlib.figure.Figure` (Agg, no pyplot state), saved as PNG and PDF atomically and without time
stamps, so ``dvc repro`` reproduces them byte for byte.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from avlib.io import atomic_open
from avlib.names import config_color, config_parts, config_title, substitute_text, suite_title, suites_title
from avlib.spread import SPREAD_TEXT
from avlib.wording import counted

COMPARISON_PREFIX = "compare_"
"""A comparison's figure is ``compare_<name>``."""
BASELINE_STYLES = {"zero": {"color": "0.55", "linestyle": ":"}, "scripted": {"color": "black", "linestyle": "-."},
                   "avoider": {"color": "#9467bd", "linestyle": (0, (5, 2, 1, 2, 1, 2))}}
"""Line style of each baseline's reference line; another baseline gets :data:`OTHER_BASELINE_STYLE`."""
OTHER_BASELINE_STYLE = {"color": "#8c564b", "linestyle": (0, (3, 1, 1, 1, 1, 1))}
AXIS_LABELS = {"evaluation": ("Episode", "Cumulative evaluation reward"),
               "authors": ("Row of the authors' log (A2C: one update)", "Return the authors logged")}
"""The (x, y) axis labels for each ``protocol.rows`` (what a row of ``episodes.csv`` holds, :class:`avlib.config.
Protocol`)."""


@dataclass(frozen=True)
class FigureSpec:
    """One figure of the paper: which suite and configurations it shows."""

    name: str
    suite: str
    configs: tuple[str, ...]
    """The configurations drawn; in :data:`FIGURES`, the paper's rows, which the analysis resolves to the suite's
    configurations of the same algorithm and paper network (``a2c-cnn`` -> ``a2c-cnn_authors``)."""
    title: str
    paper_ref: str
    paper_window: bool = False
    """Drawn with the paper's rolling window (``analysis.paper_rolling_window``, the authors' 10 rows) instead of
    ``analysis.rolling_window``."""


FIGURES = (
    FigureSpec("figure2", "vista", ("ppo-cnn", "a2c-cnn", "reinforce-cnn"),
               "PPO, A2C and REINFORCE with the CNN in VISTA", "Figure 2", paper_window=True),
    FigureSpec("figure1_left", "vista", ("ppo-vit", "a2c-vit"), "PPO and A2C with AC-ViT in VISTA", "Figure 1 (left)",
               paper_window=True),
    FigureSpec("figure3", "racecar", ("a2c-resnet50",), "A2C with ResNet50 in Racecar", "Figure 3"),
)
"""The paper's learning-curve figures."""


@dataclass
class FigureResult:
    """What a figure function drew and wrote."""

    spec: FigureSpec
    files: list[Path] = field(default_factory=list)
    plotted: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    """Configurations of the spec with no runs: skipped, and named on the figure."""
    references: list[str] = field(default_factory=list)
    """Legend labels of the horizontal reference lines: the baselines', then the convergence bar's."""
    labels: list[str] = field(default_factory=list)
    """The names of the plotted configurations in the legend (a substitute says what it stands in for)."""
    caption: str = ""
    """The caption under the axes."""
    axis_labels: tuple[str, str] = ("", "")
    """The x and y axis labels (:data:`AXIS_LABELS`)."""


def _draw(ax, c: pd.DataFrame, label: str, color: str, spread: str) -> None:
    x = c["episode"].to_numpy()
    mean = c["mean"].to_numpy()
    lo, hi = (c["min"], c["max"]) if spread == "minmax" else (c["mean"] - c["std"], c["mean"] + c["std"])
    ax.fill_between(x, lo.to_numpy(), hi.to_numpy(), color=color, alpha=0.15, linewidth=0)
    ax.plot(x, mean, color=color, alpha=0.45, linewidth=0.8)
    trials = counted(c["n_seeds"].max(), "trial")
    ax.plot(x, c["rolling"].to_numpy(), color=color, linewidth=2.2, label=f"{label} ({trials})")


def _draw_baselines(ax, baselines: pd.DataFrame | None, suite: str) -> dict[str, float]:
    """A labelled horizontal line at the mean return of each baseline of ``suite``; returns label -> level."""
    if baselines is None:
        return {}
    lines = {}
    for row in baselines[baselines["suite"] == suite].itertuples():
        label = f"{row.baseline} baseline ({row.return_mean:.1f})"
        ax.axhline(row.return_mean, linewidth=1.3, label=label, **BASELINE_STYLES.get(row.baseline, OTHER_BASELINE_STYLE))
        lines[label] = float(row.return_mean)
    return lines


def plot_learning_curves(curve: pd.DataFrame, spec: FigureSpec, out_dir: str | Path, *, window: int, bar: float,
                         spread: str = "minmax", baselines: pd.DataFrame | None = None,
                         substitutes: Mapping[str, str] | None = None, window_text: str = "episodes",
                         rows: str = "evaluation") -> FigureResult:
    """Draw one learning-curve figure and save it as ``<out_dir>/<spec.name>.png`` and ``.pdf``.

    Args:
        curve: per-episode trial statistics from :func:`avlib.analysis.summary.curves`.
        spec: the figure (suite and configurations); configurations without runs are skipped and noted.
        out_dir: folder of the figure files.
        window: rolling-mean window, for the caption.
        bar: the convergence bar of the figure's suite, drawn as a dashed line.
        spread: ``minmax`` or ``std`` band.
        baselines: the baselines table (``suite, baseline, return_mean``, :mod:`avlib.analysis.baselines`);
            those of the figure's suite are drawn as reference lines.
        substitutes: the network each substitute configuration stands in for: its legend entry and the caption
            say so.
        window_text: what the window counts, after its number in the caption (``episodes``; ``rows, the authors'``).
        rows: what a row of the runs logs (``protocol.rows``): the axes' labels (:data:`AXIS_LABELS`).
    """
    from matplotlib.figure import Figure

    if spread not in SPREAD_TEXT:
        raise ValueError(f"spread: {spread!r} is not allowed; choose one of {', '.join(SPREAD_TEXT)}")
    if rows not in AXIS_LABELS:
        raise ValueError(f"rows: {rows!r} is not allowed; choose one of {', '.join(AXIS_LABELS)}")
    result = FigureResult(spec)
    substitutes = substitutes or {}
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for config in spec.configs:
        c = curve[(curve["suite"] == spec.suite) & (curve["config"] == config)]
        if c.empty:
            result.missing.append(config)
            continue
        result.labels.append(config_title(config, substitutes.get(config)))
        _draw(ax, c, result.labels[-1], config_color(config), spread)
        result.plotted.append(config)
    levels = _draw_baselines(ax, baselines, spec.suite)
    if not result.plotted:
        top = max([bar, *levels.values()])
        ax.set_ylim(min([0.0, *levels.values()]), 1.5 * top if top > 0 else 1.0)
        ax.text(0.5, 0.3, "no runs for this figure yet", transform=ax.transAxes, ha="center", va="center", color="0.4")
    bar_label = f"convergence bar ({bar:g})"
    ax.axhline(bar, color="0.35", linestyle="--", linewidth=1.0, label=bar_label)
    result.references = [*levels, bar_label]
    result.axis_labels = AXIS_LABELS[rows]
    ax.set_xlabel(result.axis_labels[0])
    ax.set_ylabel(result.axis_labels[1])
    ax.set_title(f"{spec.paper_ref}: {spec.title}", fontsize=11)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    caption = (f"bold: trailing rolling mean ({window} {window_text}) of the trial mean; thin: trial mean; "
               f"band: {SPREAD_TEXT[spread]}")
    shown = [c for c in result.plotted if substitutes.get(c)]
    extra = [f"substitutes: {'; '.join(f'{c}: {substitute_text(config_parts(c)[1], substitutes[c])}' for c in shown)}"
             ] if shown else []
    extra += [f"not run (skipped): {', '.join(result.missing)}"] if result.missing else []
    result.caption = "\n".join([caption, *extra])
    fig.text(0.01, 0.005, result.caption, fontsize=7, color="0.3", va="bottom")
    bottom = 0.03 + 0.02 * len(extra)
    fig.get_layout_engine().set(rect=(0, bottom, 1, 1 - bottom))
    result.files = save_figure(fig, Path(out_dir) / spec.name)
    return result


def save_figure(fig, stem: Path) -> list[Path]:
    """Save ``fig`` as ``stem.png`` (150 dpi) and ``stem.pdf`` atomically, with no time stamp inside."""
    files = []
    for ext, meta in (("png", {"Software": None}), ("pdf", {"CreationDate": None, "Producer": None, "Creator": None})):
        path = stem.with_suffix(f".{ext}")
        with atomic_open(path, "wb") as fh:
            fig.savefig(fh, format=ext, dpi=150, metadata=meta)
        files.append(path)
    return files


def comparison_figures(curve: pd.DataFrame, comparisons: Mapping[str, Sequence[str]],
                       titles: Mapping[str, str]) -> list[FigureSpec]:
    """A learning-curve figure ``compare_<name>`` for each comparison of which at least two suites have runs in
    ``curve`` (with one, the suite's own figure shows them all), with every configuration of its suites, suite by
    suite; ``titles`` are the suites' display names."""
    specs = []
    for name, suites in comparisons.items():
        configs = [dict.fromkeys(curve.loc[curve["suite"] == suite, "config"]) for suite in suites]
        if sum(map(bool, configs)) >= 2:
            specs.append(FigureSpec(f"{COMPARISON_PREFIX}{name}", name, tuple(c for cs in configs for c in cs),
                                    suites_title(list(suites), titles), "beyond the paper"))
    return specs


def suite_figures(curve: pd.DataFrame, titles: Mapping[str, str]) -> list[FigureSpec]:
    """A learning-curve figure for each suite of ``curve`` that no paper figure shows (beyond the paper: a suite
    added in ``params.yaml`` gets one with every configuration it ran), named ``suite_<suite>``."""
    shown = {spec.suite for spec in FIGURES}
    return [FigureSpec(f"suite_{suite}", str(suite), tuple(dict.fromkeys(rows["config"])),
                       f"Every configuration of {suite_title(str(suite), titles)}", "beyond the paper")
            for suite, rows in curve.groupby("suite", sort=False) if suite not in shown]
