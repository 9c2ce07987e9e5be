"""Suites analysed together (``analysis.comparisons``): on- against off-policy on one task, for example.

A comparison pools the rows of its suites under the comparison's name as their ``suite``, so the per-suite
functions of :mod:`avlib.analysis.summary` and :mod:`avlib.plots` apply unchanged. The suites of one comparison
share a task, overrides, budget and convergence bar and never a configuration name (:class:`avlib.config.Params`
checks both), so their scores are on one scale and a configuration stays one row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import pandas as pd

from avlib.analysis import summary
from avlib.analysis.config import AnalysisConfig, suite_bar


def pooled(df: pd.DataFrame, comparisons: Mapping[str, Sequence[str]]) -> pd.DataFrame:
    """The rows of each comparison's suites, relabelled ``suite = <comparison name>``, one comparison after the
    other (a row of a suite in two comparisons appears once under each)."""
    parts = [df[df["suite"].isin(suites)].assign(suite=name) for name, suites in comparisons.items()]
    return pd.concat(parts, ignore_index=True) if parts else df.iloc[0:0]


def improvement_rows(final: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """P(X > Y) for each pair of configurations from different suites of a comparison (``suite`` = its name);
    pairs within one suite are in that suite's own rows already. A comparison whose runs hold one configuration
    in two of its suites (possible for runs from outside ``params.yaml``, which refuses it) is left out: its name
    would stand for two sets of runs."""
    rows = []
    for name, suites in cfg.comparisons.items():
        scores = final[final["suite"].isin(suites)]
        if (scores.groupby("config")["suite"].nunique() > 1).any():
            continue
        home = dict(zip(scores["config"], scores["suite"], strict=False))
        table = summary.improvement_table(scores.assign(suite=name), cfg)
        rows.append(table[table["x"].map(home) != table["y"].map(home)])
    return pd.concat(rows, ignore_index=True) if rows else summary.improvement_table(final.iloc[0:0], cfg)


def pooled_baselines(baselines: pd.DataFrame | None, comparisons: Mapping[str, Sequence[str]]) -> pd.DataFrame | None:
    """Each comparison's baseline lines: every baseline once, from the first of its suites that has it (the
    suites share a task, so their baselines agree)."""
    if baselines is None:
        return None
    parts = []
    for name, suites in comparisons.items():
        rows = baselines[baselines["suite"].isin(suites)]
        rows = rows.assign(order=rows["suite"].map({s: k for k, s in enumerate(suites)})).sort_values("order", kind="stable")
        parts.append(rows.drop_duplicates("baseline").drop(columns="order").assign(suite=name))
    return pd.concat(parts, ignore_index=True) if parts else baselines.iloc[0:0]


def bars(suite_bars: Mapping[str, float], comparisons: Mapping[str, Sequence[str]]) -> dict[str, float]:
    """The convergence bar of each comparison: its first suite's (they are equal), keyed by its name."""
    return {name: suite_bar(suite_bars, suites[0]) for name, suites in comparisons.items()}


