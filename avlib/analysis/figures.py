"""The paper's figures from the analysis outputs: which to draw, with the comparisons pooled and the bars resolved.

:mod:`avlib.plots` draws one figure from a curve table; this module decides what goes into each: the paper's
figures, one per suite beyond them, and one per comparison of suites (their curves and baselines pooled under
the comparison's name, :mod:`avlib.analysis.comparisons`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import pandas as pd

from avlib import plots
from avlib.analysis import comparisons as compare
from avlib.analysis.config import suite_bar, titles_of


def draw_paper_figures(curve: pd.DataFrame, out_dir: str | Path, *, window: int, bars: Mapping[str, float],
                       spread: str = "minmax", baselines: pd.DataFrame | None = None,
                       comparisons: Mapping[str, Sequence[str]] | None = None,
                       suite_titles: Mapping[str, str] | None = None) -> list[plots.FigureResult]:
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
    """
    comparisons = comparisons or {}
    suite_titles = suite_titles or {}
    compared = plots.comparison_figures(curve, comparisons, suite_titles)
    drawn = {spec.suite: comparisons[spec.suite] for spec in compared}
    specs = [*plots.FIGURES, *plots.suite_figures(curve, titles_of(suite_titles, comparisons)), *compared]
    curve = pd.concat([curve, compare.pooled(curve, drawn)], ignore_index=True)
    bars = dict(bars) | compare.bars(bars, drawn)
    if baselines is not None:
        baselines = pd.concat([baselines, compare.pooled_baselines(baselines, drawn)], ignore_index=True)
    return [plots.plot_learning_curves(curve, spec, out_dir, window=window, bar=suite_bar(bars, spec.suite),
                                       spread=spread, baselines=baselines) for spec in specs]
