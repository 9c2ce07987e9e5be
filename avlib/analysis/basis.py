"""Which runs and episodes each configuration is analysed on: the rule for incomplete runs.

A trial mean taken over whatever seeds exist at each episode mixes 4 trials early with 3 late, and Table 1's
Pearson r then measures the change of the trial set as much as learning. :func:`analysed_runs` is the one
place that decides, per configuration, which runs count (``analysis.incomplete``: ``common`` keeps all,
``exclude`` drops the incomplete ones) and then keeps only the episodes every counted run has. Every table,
curve and figure is computed from its result, and its ``basis`` text says what was done.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

KEYS = ["suite", "config"]


@dataclass
class Basis:
    """The analysed episodes and, per configuration, what they are."""

    episodes: pd.DataFrame
    """The tidy run table restricted to the counted runs and their common episodes."""
    table: pd.DataFrame
    """One row per analysed configuration: ``suite, config, trials, episodes, planned, incomplete, excluded, basis``."""
    notes: list[str] = field(default_factory=list)
    """One line per configuration with incomplete runs (which, and what was done), and per one left out."""


def basis_text(complete: int, incomplete: int, excluded: int, common: int, planned: int) -> str:
    """What a configuration was analysed on, e.g. ``4 complete``, ``common 150 of 250 (1 incomplete)``,
    ``3 complete, 1 incomplete excluded``."""
    text = f"common {common} of {planned} ({incomplete} incomplete)" if incomplete else f"{complete} complete"
    if excluded:
        text += f", {excluded} incomplete excluded"
    if not incomplete and common < planned:
        text += f"; common {common} of {planned}"
    return text


def _common_episodes(runs: pd.DataFrame) -> pd.DataFrame:
    """Rows of the episodes that every seed of ``runs`` has."""
    seeds = runs["seed"].nunique()
    present = runs.groupby("episode")["seed"].nunique()
    return runs[runs["episode"].isin(present.index[present == seeds])]


def _incomplete_note(suite: str, config: str, states: pd.DataFrame, text: str) -> str:
    runs = "; ".join(f"seed {s.seed}: {s.rows} of {int(s.planned) if pd.notna(s.planned) else '?'} episodes, "
                     f"status {s.status}" for s in states.itertuples())
    return f"{suite}/{config}: analysed on {text}; incomplete {runs}"


def analysed_runs(episodes: pd.DataFrame, runs: pd.DataFrame, incomplete: str) -> Basis:
    """Apply the incomplete-run rule to every configuration.

    Args:
        episodes: the tidy table of :func:`avlib.analysis.load.load_runs`.
        runs: its per-run table (``suite, config, seed, rows, planned, status, complete``).
        incomplete: ``common`` (all runs, on their common episodes) or ``exclude`` (complete runs only, on
            their common episodes).

    Returns:
        The analysed episodes, the basis per configuration and notes; a configuration left with no run or
        no common episode is left out (and noted).
    """
    if incomplete not in ("common", "exclude"):
        raise ValueError(f"incomplete: {incomplete!r} is not allowed; choose 'common' or 'exclude'")
    kept, rows, notes = [], [], []
    for (suite, config), states in runs.groupby(KEYS, sort=False):
        partial = states[~states["complete"].astype(bool)]
        counted = states if incomplete == "common" else states[states["complete"].astype(bool)]
        group = episodes[(episodes["suite"] == suite) & (episodes["config"] == config)
                         & episodes["seed"].isin(counted["seed"])]
        common = _common_episodes(group)
        if common.empty:
            notes.append(f"{suite}/{config}: left out, no {'complete run' if counted.empty else 'episode common to its runs'}"
                         f" to analyse ({len(partial)} of {len(states)} runs incomplete)")
            continue
        planned = int(pd.concat([states["rows"], states["planned"]]).max())  # the longest run or plan
        n_common = int(common["episode"].nunique())
        n_partial = len(partial) if incomplete == "common" else 0
        excluded = len(states) - len(counted)
        text = basis_text(len(counted) - n_partial, n_partial, excluded, n_common, planned)
        rows.append({"suite": suite, "config": config, "trials": len(counted), "episodes": n_common, "planned": planned,
                     "incomplete": len(partial), "excluded": excluded, "basis": text})
        if len(partial) or n_common < planned:
            notes.append(_incomplete_note(suite, config, partial, text) if len(partial) else f"{suite}/{config}: {text}")
        kept.append(common)
    if not kept:
        raise ValueError("no configuration has a run to analyse (every run is incomplete and "
                         "analysis.incomplete is 'exclude'); wait for training or set analysis.incomplete: common")
    columns = [*KEYS, "trials", "episodes", "planned", "incomplete", "excluded", "basis"]
    return Basis(pd.concat(kept).reset_index(drop=True), pd.DataFrame(rows, columns=columns), notes)
