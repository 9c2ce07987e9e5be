"""The paper's figures from the analysis outputs: which to draw, with the comparisons pooled and the bars resolved.

:mod:`avlib.plots` draws one figure from a curve table; this module decides what goes into each: the paper's
figures (their rows resolved to the suite's configurations by paper network, those of VISTA drawn with the authors'
rolling window), one per suite beyond them, and one per comparison of suites (their curves and baselines pooled
under the comparison's name, :mod:`avlib.analysis.comparisons`). Substitutes are labelled in every one.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path

import pandas as pd

from avlib import plots
from avlib.analysis import comparisons as compare
from avlib.analysis import trend
from avlib.analysis.config import substitute_of, suite_bar, titles_of
from avlib.analysis.published import resolve_config

PAPER_WINDOW_TEXT = "rows, the authors' window"
"""What the paper window counts, in a caption (a row: an episode, or under the authors' A2C logs an update)."""


def resolved_spec(spec: plots.FigureSpec, curve: pd.DataFrame) -> plots.FigureSpec:
    """``spec`` with each paper row it names replaced by the suite's configuration that runs it (a name no
    configuration runs is kept, and drawn as not run)."""
    present = list(dict.fromkeys(curve.loc[curve["suite"] == spec.suite, "config"]))
    return replace(spec, configs=tuple(resolve_config(c, present) or c for c in spec.configs))


def with_rolling(curve: pd.DataFrame, window: int) -> pd.DataFrame:
    """``curve`` with its ``rolling`` column recomputed as the trailing mean of ``mean`` over ``window`` rows."""
    out = curve.copy()
    for _, rows in out.groupby(["suite", "config"], sort=False):
        rows = rows.sort_values("episode", kind="stable")
        out.loc[rows.index, "rolling"] = trend.rolling_mean(rows["mean"].to_numpy(), window)
    return out


def draw_paper_figures(curve: pd.DataFrame, out_dir: str | Path, *, window: int, bars: Mapping[str, float],
                       spread: str = "minmax", baselines: pd.DataFrame | None = None,
                       comparisons: Mapping[str, Sequence[str]] | None = None,
                       suite_titles: Mapping[str, str] | None = None, paper_window: int | None = None,
                       substitutes: Mapping[str, Mapping[str, str]] | None = None,
                       row_logs: Mapping[str, str] | None = None) -> list[plots.FigureResult]:
    """All of :data:`avlib.plots.FIGURES`, then one figure per other suite, then one per comparison; figures whose
    configurations are all missing are still written (with a note).

    Args:
        curve: the curves table (:func:`avlib.analysis.pipeline.read_curves`).
        out_dir: the figures folder.
        window: rolling-mean window, for the captions.
        bars: the suites' convergence bars (``suites.<suite>.convergence_bar``, see
            :func:`avlib.analysis.config.suite_bar`).
        spread: ``minmax`` or ``std`` band.
        baselines: the baselines table, or ``None``.
        comparisons: the suites analysed together (``analysis.comparisons``), each drawn as ``compare_<name>``.
        suite_titles: display names of the suites (``suites.<suite>.title``).
        paper_window: the rolling window of the figures marked ``paper_window`` (``analysis.paper_rolling_window``;
            ``None``: ``window``).
        substitutes: per suite, the network each substitute configuration stands in for
            (``analysis.substitutes``).
        row_logs: per suite, what its runs' rows log (``analysis.row_logs``; a comparison: its first suite's;
            missing: ``evaluation``), for the axes.
    """
    comparisons = comparisons or {}
    suite_titles = suite_titles or {}
    substitutes = substitutes or {}
    row_logs = dict(row_logs or {})
    row_logs |= {name: row_logs.get(suites[0], "evaluation") for name, suites in comparisons.items()}
    compared = plots.comparison_figures(curve, comparisons, suite_titles)
    drawn = {spec.suite: comparisons[spec.suite] for spec in compared}
    specs = [*(resolved_spec(spec, curve) for spec in plots.FIGURES),
             *plots.suite_figures(curve, titles_of(suite_titles, comparisons)), *compared]
    curve = pd.concat([curve, compare.pooled(curve, drawn)], ignore_index=True)
    paper_curve = with_rolling(curve, paper_window) if paper_window else curve
    bars = dict(bars) | compare.bars(bars, drawn)
    if baselines is not None:
        baselines = pd.concat([baselines, compare.pooled_baselines(baselines, drawn)], ignore_index=True)
    results = []
    for spec in specs:
        paper = spec.paper_window and paper_window is not None
        marked = {c: s for c in spec.configs if (s := substitute_of(substitutes, comparisons, spec.suite, c))}
        results.append(plots.plot_learning_curves(
            paper_curve if paper else curve, spec, out_dir, window=paper_window if paper else window,
            bar=suite_bar(bars, spec.suite), spread=spread, baselines=baselines, substitutes=marked,
            window_text=PAPER_WINDOW_TEXT if paper else "episodes", rows=row_logs.get(spec.suite, "evaluation")))
    return results


def draw_from_settings(curve: pd.DataFrame, out_dir: str | Path, settings: Mapping, baselines: pd.DataFrame | None
                       ) -> list[plots.FigureResult]:
    """:func:`draw_paper_figures` with the analysis settings (``dataclasses.asdict`` of
    :class:`avlib.analysis.config.AnalysisConfig`, as ``tables/manifest.json`` holds them)."""
    return draw_paper_figures(curve, out_dir, window=settings["rolling_window"], bars=settings["convergence_bar"],
                              spread=settings["spread"], baselines=baselines, comparisons=settings["comparisons"],
                              suite_titles=settings["suite_titles"], paper_window=settings["paper_rolling_window"],
                              substitutes=settings["substitutes"], row_logs=settings["row_logs"])
