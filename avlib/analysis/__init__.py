"""Analysis of training runs: the paper's Table 1 and the statistics beyond it.

- :mod:`avlib.analysis.load`: discover and validate run folders into one tidy table.
- :mod:`avlib.analysis.basis`: the rule for incomplete runs (``analysis.incomplete``), applied once for all tables.
- :mod:`avlib.analysis.baselines`: read, validate and summarise the baseline policies' evaluation episodes.
- :mod:`avlib.analysis.stats`, :mod:`avlib.analysis.trend`: pure statistics (Pearson, IQM, stratified
  bootstrap, probability of improvement, Mann-Kendall with Hamed-Rao, convergence).
- :mod:`avlib.analysis.summary`, :mod:`avlib.analysis.tables`: per-configuration tables and their renderings.
- :mod:`avlib.analysis.published`: the paper's Table 1 numbers and claims, as data, keyed by paper network.
- :mod:`avlib.analysis.substitutes`: the network each substitute configuration stands in for, in every table.
- :mod:`avlib.analysis.claims`: each claim of the paper checked against the runs (the verdict rule).
- :mod:`avlib.analysis.config`: :class:`~avlib.analysis.config.AnalysisConfig`, the schema of ``params.yaml``'s
  ``analysis`` block (read by every stage: this package's ``__init__`` imports nothing).
- :mod:`avlib.analysis.pipeline`: :func:`~avlib.analysis.pipeline.analyze`, the stage that writes all of it.
- :mod:`avlib.analysis.figures`: which figures to draw (:mod:`avlib.plots` draws them).
- :mod:`avlib.analysis.transfer`: the paired statistics of ``avlib bench transfer``.
- :mod:`avlib.analysis.paper`: ``paper/README.md`` from the analysis outputs, and evaluation videos.

Example:
    >>> from avlib.analysis.pipeline import analyze
    >>> result = analyze("data/runs", "data/analysis")          # doctest: +SKIP
    >>> result.tables["table1"][["config", "pearson_r", "p_value"]]  # doctest: +SKIP
"""
