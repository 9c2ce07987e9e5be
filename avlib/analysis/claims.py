"""Check the paper's claims (:data:`avlib.analysis.published.PAPER_CLAIMS`) against the analysed runs.

Each part of a claim is decided by one interval and one reference level: the probability of improvement
P(X > Y) with its bootstrap CI against 0.5 when two configurations are compared, or the final-performance
IQM with its CI against the suite's convergence bar. :func:`verdict` is the only place the rule is applied
and :data:`RULE_TEXT` the only place it is put into words; :func:`combine` turns the parts' verdicts into
the claim's. A part names the paper's rows (``ppo-cnn``); each is resolved to the suite's configuration of that
algorithm and paper network (:func:`avlib.analysis.published.resolve_config`: the name itself, else e.g.
``a2c-cnn_authors``), and a substitute is named as one. The numbers come from the analysis tables (``improvement``,
``final_iqm``, ``table1``, ``convergence``), so the claims table repeats them with the budget (trials x episodes)
behind each side.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from avlib.analysis.published import PAPER_CLAIMS, Claim, Part, resolve_config
from avlib.analysis.stats import Interval
from avlib.analysis.summary import KEYS, TRAINED
from avlib.names import config_title

MIN_RUNS = 3
"""Fewest runs per side for a verdict: a bootstrap over one or two runs gives an interval that says little."""
IMPROVEMENT_REFERENCE = 0.5
"""P(X > Y) of two configurations that score alike."""

SUPPORTED = "supported"
NOT_SUPPORTED = "not supported"
OVERLAP = "inconclusive (CI overlaps the reference)"
FEW_RUNS = f"inconclusive (fewer than {MIN_RUNS} runs)"
NOT_RUN = "not run"
RULE_TEXT = (
    "Each claim is split into parts, and each part is decided by one interval and a reference. A comparison "
    "of two configurations uses the probability of improvement P(X > Y) (a run of X scores above a run of Y, "
    f"final performance) with its bootstrap CI, against {IMPROVEMENT_REFERENCE:g}; a claim about convergence "
    "uses the final-performance IQM with its CI, against the suite's convergence bar. A part is "
    f"**{NOT_RUN}** when a configuration has no runs (or the two were not run on the same tasks) and "
    f"**{FEW_RUNS}** when a side has fewer than {MIN_RUNS} runs; otherwise it is **{SUPPORTED}** when the CI "
    f"lies wholly on the claimed side of the reference, **{NOT_SUPPORTED}** when it lies wholly on the other "
    f"side, and **{OVERLAP}** when it contains the reference. A claim is {NOT_SUPPORTED} if any part is, else "
    f"{NOT_RUN} if any part is, else inconclusive if any part is, and {SUPPORTED} only when every part is. "
    "The final IQMs, the budget (trials x episodes analysed, and how incomplete runs were treated) and the "
    "convergence of each side are given beside each part; a part whose sides were analysed on different "
    "numbers of episodes says so: with runs still training, their final performance then comes from "
    "different stages of training; with complete runs, the sides log different numbers of rows.")
"""The verdict rule, as the paper README states it."""

SIDE_COLUMNS = {
    "table1": {"trials": "trials", "episodes": "episodes", "basis": "basis", "incomplete": "incomplete",
               "substitute_for": "substitute_for"},
    "final_iqm": {"iqm": "iqm", "ci_low": "iqm_low", "ci_high": "iqm_high", "runs": "runs", "k": "k"},
    "convergence": {"episode": "converged_at", "runs_converged": "runs_converged", "bar": "bar"},
}
"""Columns each side of a part takes from each analysis table (renamed), prefixed ``x_`` or ``y_``."""


def verdict(interval: Interval | None, reference: float, above: bool, runs: int) -> str:
    """The verdict on one part of a claim (the rule of :data:`RULE_TEXT`).

    Args:
        interval: the statistic and its CI, or ``None`` when a configuration was not run.
        reference: the level the claim puts the statistic above or below.
        above: whether the claim puts it above (``False``: below).
        runs: the fewest runs on any side.
    """
    if interval is None or any(math.isnan(v) for v in (interval.low, interval.high, reference)):
        return NOT_RUN
    if runs < MIN_RUNS:
        return FEW_RUNS
    if interval.low > reference:
        return SUPPORTED if above else NOT_SUPPORTED
    if interval.high < reference:
        return NOT_SUPPORTED if above else SUPPORTED
    return OVERLAP


def combine(verdicts: Sequence[str]) -> str:
    """A claim's verdict from its parts': any part not supported, else any not run, else any inconclusive."""
    for decisive in (NOT_SUPPORTED, NOT_RUN):
        if decisive in verdicts:
            return decisive
    return next((v for v in verdicts if v != SUPPORTED), SUPPORTED)


def sides(tabs: dict[str, pd.DataFrame]) -> pd.DataFrame:
    """Per ``(suite, config)`` of trained runs: budget, final IQM with CI, and convergence (:data:`SIDE_COLUMNS`)."""
    frames = []
    for name, cols in SIDE_COLUMNS.items():
        t = tabs[name]
        t = t[t["kind"] == TRAINED] if "kind" in t else t  # baselines are reference policies, not configurations
        frames.append(t.set_index(KEYS)[list(cols)].rename(columns=cols))
    return pd.concat(frames, axis=1)


def improvement(table: pd.DataFrame, suite: str, x: str, y: str) -> Interval | None:
    """P(X > Y) with its CI from the improvement table, which holds each pair once (in paper order)."""
    s = table[table["suite"] == suite]
    row = s[(s["x"] == x) & (s["y"] == y)]
    if len(row):
        return Interval(float(row["p_improvement"].iloc[0]), float(row["ci_low"].iloc[0]), float(row["ci_high"].iloc[0]))
    row = s[(s["x"] == y) & (s["y"] == x)]
    if len(row):  # P(X > Y) = 1 - P(Y > X) (ties count one half), on the same resamples
        return Interval(1 - float(row["p_improvement"].iloc[0]), 1 - float(row["ci_high"].iloc[0]),
                        1 - float(row["ci_low"].iloc[0]))
    return None


def _side(table: pd.DataFrame, prefix: str, suite: str, config: str | None) -> dict:
    """The :func:`sides` row of ``config`` with ``prefix`` on its column names; NaN when it was not run."""
    present = config is not None and (suite, config) in table.index
    row = table.loc[(suite, config)] if present else None
    return {f"{prefix}{col}": row[col] if present else math.nan for col in table.columns}


def resolved(part: Part, table: pd.DataFrame) -> Part:
    """``part`` with its configurations resolved to those of its suite in ``table`` (:func:`sides`) that run the
    paper rows it names (:func:`avlib.analysis.published.resolve_config`); a name none runs is kept."""
    present = [config for suite, config in table.index if suite == part.suite]
    def find(config: str | None) -> str | None:
        return None if config is None else resolve_config(config, present) or config
    return Part(part.suite, find(part.config), find(part.than), part.above)


def _title(side: dict, prefix: str, config: str) -> str:
    """A side's configuration by the paper's name, marked when it is a substitute."""
    substitute = side[f"{prefix}substitute_for"]
    return config_title(config, substitute if isinstance(substitute, str) and substitute else None)


def _part_row(part: Part, tabs: dict[str, pd.DataFrame], table: pd.DataFrame) -> dict:
    """The claims-table row of one part: its interval, reference and verdict, and both sides (``table``: :func:`sides`)."""
    part = resolved(part, table)
    missing = [f"{part.suite}/{c}" for c in (part.config, part.than) if c is not None and (part.suite, c) not in table.index]
    x, y = _side(table, "x_", part.suite, part.config), _side(table, "y_", part.suite, part.than)
    side = "above" if part.above else "below"
    if part.than is None:  # final performance against the suite's convergence bar
        text, statistic, reference = f"{_title(x, 'x_', part.config)} {side} the convergence bar", "final IQM", x["x_bar"]
        interval = None if missing else Interval(x["x_iqm"], x["x_iqm_low"], x["x_iqm_high"])
        runs = x["x_runs"]
    else:  # two configurations
        text = f"{_title(x, 'x_', part.config)} {side} {_title(y, 'y_', part.than)}"
        statistic, reference = "P(X > Y)", IMPROVEMENT_REFERENCE
        interval = None if missing else improvement(tabs["improvement"], part.suite, part.config, part.than)
        runs = min(x["x_runs"], y["y_runs"])
    note = f"no runs of {', '.join(missing)}" if missing else ("not run on the same tasks" if interval is None else "")
    if not note and part.than is not None and x["x_episodes"] != y["y_episodes"]:
        counts = f"({int(x['x_episodes'])} and {int(y['y_episodes'])})"
        note = (f"the sides were analysed on different numbers of episodes {counts}, so their final performance "
                "comes from different stages of training" if x["x_incomplete"] or y["y_incomplete"] else
                f"every run of both sides is complete, in different numbers of rows {counts} (e.g. the authors' "
                "PPO logs no row for its first episode)")
    value, low, high = (interval.value, interval.low, interval.high) if interval else (math.nan,) * 3
    return {"part": text, "suite": part.suite, "x": part.config, "y": part.than, "statistic": statistic, "value": value,
            "ci_low": low, "ci_high": high, "reference": reference,
            "verdict": verdict(interval, reference, part.above, 0 if missing else int(runs)), "note": note, **x, **y}


def claims_table(tabs: dict[str, pd.DataFrame], claims: Sequence[Claim] = PAPER_CLAIMS) -> pd.DataFrame:
    """One row per part of each claim: its statistic with CI, reference, verdict, the claim's verdict, both sides.

    Args:
        tabs: the analysis tables (:func:`avlib.analysis.pipeline.compute`): ``table1``, ``final_iqm``,
            ``improvement`` and ``convergence`` are read.
        claims: the claims to check (default: the paper's).
    """
    table = sides(tabs)
    rows = []
    for claim in claims:
        parts = [_part_row(part, tabs, table) for part in claim.parts]
        overall = combine([p["verdict"] for p in parts])
        rows += [{"claim": claim.key, "claim_text": claim.text, "quote": claim.quote, "claim_verdict": overall, **p}
                 for p in parts]
    return pd.DataFrame(rows)
