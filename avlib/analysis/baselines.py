"""Reference policies: the returns of a zero-action and a scripted driver next to the trained runs.

:mod:`avlib.baselines` evaluates each baseline on the protocol's evaluation seeds and writes one
``<suite>.csv`` per suite (``suite`` = the runs folder's suite name) with one row per evaluation episode and
the columns of :data:`COLUMNS`. Here they are read and validated (:func:`read_baselines`), summarised per
suite and baseline (:func:`baselines_table`, ``tables/baselines.csv``), added as marked rows to the
final-performance table (:func:`final_rows`) and drawn as reference lines in the figures. They never enter
Table 1, the improvement table or the trend tests, which are about training.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from avlib.analysis import load, stats
from avlib.analysis.config import AnalysisConfig
from avlib.analysis.summary import SUITE_ORDER, cause_shares, rank, terminal_causes
from avlib.columns import BASELINE_COLUMNS as COLUMNS

TEXT_COLUMNS = ("suite", "env_id", "reward", "baseline", "terminal")
FINITE_COLUMNS = ("episode", "seed", "return", "steps", "completion")
"""Columns that must be finite numbers on every row (``distance_m`` may be empty)."""
BASELINE_ORDER = ("zero", "scripted", "avoider")
"""Order of the baselines in tables and legends; others follow alphabetically."""
BASELINE_PREFIX = "baseline:"
"""Prefix of a baseline's ``config`` in the final-performance table, e.g. ``baseline:zero``."""


def read_baselines(folder: str | Path) -> pd.DataFrame:
    """Every ``*.csv`` in ``folder``, validated, as one table in suite and baseline order.

    Raises:
        FileNotFoundError: the folder is missing or holds no CSV file.
        RunsError: a column is missing, a number is not one, a name is empty or a file's ``suite`` is not
            its file name; the message names the file, the column and the row.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: baselines folder does not exist; run `avlib baselines` or leave it out")
    files = sorted(folder.glob("*.csv"))
    if not files:
        raise FileNotFoundError(f"{folder}: no <suite>.csv baseline files in it")
    table = pd.concat([read_baseline_file(csv) for csv in files], ignore_index=True)
    return _ordered(table)


def read_baseline_file(csv: Path) -> pd.DataFrame:
    """One validated ``<suite>.csv`` (see :func:`read_baselines`)."""
    df = load.read_csv(csv, COLUMNS, text_columns=TEXT_COLUMNS, writer="avlib.baselines")
    if df.empty:
        raise load.RunsError(f"{csv}: has no rows; each evaluation episode of a baseline must have one")
    load.check_numeric(df, csv, [c for c in COLUMNS if c not in TEXT_COLUMNS], FINITE_COLUMNS)
    df["terminal"] = df["terminal"].fillna("").astype(str).str.strip().replace("", load.TIME_LIMIT)
    for col in ("suite", "env_id", "reward", "baseline"):
        empty = df[col].fillna("").astype(str).str.strip() == ""
        if empty.any():
            row = int(np.flatnonzero(empty.to_numpy())[0])
            raise load.RunsError(f"{csv}: column {col} row {row + 1}: is empty; name the {col} on every row")
    wrong = df["suite"] != csv.stem
    if wrong.any():
        row = int(np.flatnonzero(wrong.to_numpy())[0])
        raise load.RunsError(f"{csv}: column suite row {row + 1}: {df['suite'].iloc[row]!r} is not the file's suite "
                             f"{csv.stem!r}; write each suite's baselines to <suite>.csv")
    return df


def _ordered(df: pd.DataFrame) -> pd.DataFrame:
    keys = {"suite": SUITE_ORDER, "baseline": BASELINE_ORDER}
    return df.sort_values(["suite", "baseline"], key=lambda s: rank(s, keys[s.name]), kind="stable").reset_index(drop=True)


def _per_task(df: pd.DataFrame) -> list[np.ndarray]:
    """Episode returns per evaluation task (``env_id``), the strata of the bootstrap."""
    return [t["return"].to_numpy(float) for _, t in df.groupby("env_id", sort=True)]


def _ci(df: pd.DataFrame, cfg: AnalysisConfig, statistic=None) -> stats.Interval:
    kwargs = {"statistic": statistic} if statistic is not None else {}
    return stats.stratified_bootstrap_ci(_per_task(df), reps=cfg.bootstrap_reps, confidence=cfg.confidence,
                                         seed=cfg.bootstrap_seed, **kwargs)


def _mean(a: np.ndarray) -> np.ndarray:
    return a.mean(axis=1)


def baselines_table(episodes: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """Per suite and baseline: mean return with a bootstrap CI, mean steps, completion and terminal-cause shares."""
    all_causes = sorted(terminal_causes(episodes["terminal"]).unique())
    rows = []
    for (suite, baseline), b in episodes.groupby(["suite", "baseline"], sort=False):
        ci = _ci(b, cfg, _mean)
        row = {"suite": suite, "baseline": baseline, "env_id": "|".join(sorted(b["env_id"].unique())),
               "reward": "|".join(sorted(b["reward"].unique())), "episodes": len(b), "return_mean": ci.value,
               "ci_low": ci.low, "ci_high": ci.high, "steps_mean": float(b["steps"].mean()),
               "completion_mean": float(b["completion"].mean())}
        rows.append(row | cause_shares(terminal_causes(b["terminal"]), all_causes))
    return pd.DataFrame(rows)


def final_rows(episodes: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """Rows of the final-performance table for the baselines: IQM of the episode returns with its CI, and the mean.

    ``config`` is ``baseline:<name>`` and ``kind`` is ``baseline``; ``runs`` counts evaluation episodes and
    ``k`` (the last-K window of a training run) is missing.
    """
    rows = []
    for (suite, baseline), b in episodes.groupby(["suite", "baseline"], sort=False):
        ci = _ci(b, cfg)
        rows.append({"suite": suite, "config": f"{BASELINE_PREFIX}{baseline}", "kind": "baseline", "iqm": ci.value,
                     "ci_low": ci.low, "ci_high": ci.high, "mean": float(b["return"].mean()), "runs": len(b),
                     "tasks": b["env_id"].nunique(), "k": pd.NA})
    return pd.DataFrame(rows)


def read_table(analysis_dir: str | Path) -> pd.DataFrame | None:
    """``tables/baselines.csv`` of an analysis folder, or ``None`` when it was analysed without baselines."""
    path = Path(analysis_dir) / "tables" / "baselines.csv"
    return pd.read_csv(path) if path.exists() else None
