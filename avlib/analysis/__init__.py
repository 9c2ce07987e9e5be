"""Analysis of training runs: the paper's Table 1 and the statistics beyond it.

- :mod:`avlib.analysis.load`: discover and validate run folders into one tidy table.
- :mod:`avlib.analysis.basis`: the rule for incomplete runs (``analysis.incomplete``), applied once for all tables.
- :mod:`avlib.analysis.baselines`: read, validate and summarise the baseline policies' evaluation episodes.
- :mod:`avlib.analysis.stats`, :mod:`avlib.analysis.trend`: pure statistics (Pearson, IQM, stratified
  bootstrap, probability of improvement, Mann-Kendall with Hamed-Rao, convergence).
- :mod:`avlib.analysis.summary`, :mod:`avlib.analysis.tables`: per-configuration tables and their renderings.
- :mod:`avlib.analysis.published`: the paper's Table 1 numbers and claims, as data.
- :mod:`avlib.analysis.claims`: each claim of the paper checked against the runs (the verdict rule).
- :mod:`avlib.analysis.pipeline`: :func:`analyze`, the stage that writes all of it (and the figures).
- :mod:`avlib.analysis.paper`: ``paper/README.md`` from the analysis outputs, and evaluation videos.

Example:
    >>> from avlib.analysis import analyze
    >>> result = analyze("data/runs", "data/analysis")          # doctest: +SKIP
    >>> result.tables["table1"][["config", "pearson_r", "p_value"]]  # doctest: +SKIP
"""

from typing import Any

from avlib.analysis.config import AnalysisConfig

__all__ = ["Analysis", "AnalysisConfig", "RunsError", "analyze", "load_runs"]

_LAZY = {"Analysis": "pipeline", "analyze": "pipeline", "RunsError": "load", "load_runs": "load"}
"""Names imported on first use: ``avlib.config`` reads :class:`AnalysisConfig` (the schema of ``params.yaml``'s
``analysis`` block) in every stage, so importing the package must not load the statistics code, and a training
stage depends on this file and ``config.py`` only."""


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"avlib.analysis.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'avlib.analysis' has no attribute {name!r}")
