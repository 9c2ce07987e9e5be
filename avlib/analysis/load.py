"""Discover training runs and load them into one tidy table.

A run lives at ``<root>/<suite>/<algo>-<model>/seed<k>/`` (or ``trial<k>/``, the pipeline's trial slots)
and holds ``episodes.csv`` (one row per training episode, each followed by one evaluation episode: the
paper's Algorithm 1) and ``run.json`` (what ran; its ``seed`` is authoritative). Slots without
``episodes.csv`` (e.g. the ``skipped.json`` marker of a profile with fewer trials) are ignored. The loaded
table has one row per (run, episode) with the identifying columns ``suite, config, algo, model, seed,
env_id, lr`` in front of the CSV's own columns; a second table has one row per run with its length, the
length ``run.json`` planned and its ``status`` (what :mod:`avlib.analysis.basis` needs to treat incomplete runs).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from avlib.paths import portable

REQUIRED_COLUMNS = (
    "episode", "train_return", "train_steps", "eval_return", "eval_steps", "eval_completion", "eval_terminal",
    "env_steps", "wall_s",
)
"""Columns every ``episodes.csv`` must have (the trainer writes more: its algorithm's diagnostics among them)."""
FINITE_COLUMNS = ("episode", "eval_return", "eval_steps", "eval_completion")
"""Columns the analysis computes with: they must be numbers on every row."""
OPTIONAL_NUMERIC = ("eval_distance_m",)
VALUE_RANGES = {"eval_return": (-1e6, 1e6), "eval_steps": (0, 1e9), "eval_completion": (0.0, 1.0)}
"""What the analysis computes with may only hold values an episode can give (a return of 1e308 would turn the
tables' means into inf, a completion of 7.5 would enter the driving table)."""
TERMINAL_CAUSES = ("crash", "out_of_lane", "max_rotation", "route_end",  # VISTA lane following (envs.vista.reward)
                   "off_road", "passed",  # VISTA overtaking (envs.vista.overtake)
                   "off_track", "finished", "stuck", "time_limit")  # Racecar (envs.racecar.env)
"""The ``eval_terminal`` values the environments record (empty: truncated, read as :data:`TIME_LIMIT`)."""
ID_COLUMNS = ("suite", "config", "algo", "model", "seed", "env_id", "lr")
TIME_LIMIT = "time_limit"
"""Terminal cause recorded for an evaluation episode that was truncated (empty cell in the CSV)."""
COMPLETE = "complete"
"""``run.json`` status of a run that trained all its planned episodes (the trainer's last write)."""

_SEED_DIR = re.compile(r"^(seed|trial)(\d+)$")


class RunsError(ValueError):
    """A run folder or its files do not have the expected layout or content."""


@dataclass
class Runs:
    """All loaded runs: the tidy per-episode table and what was noticed while loading."""

    episodes: pd.DataFrame
    """One row per (run, episode); identifying columns first."""
    notes: list[str] = field(default_factory=list)
    """Human-readable remarks (skipped folders, short runs), repeated in the reports."""
    runs: pd.DataFrame = field(default_factory=pd.DataFrame)
    """One row per run: ``suite, config, seed, rows, planned, status, complete`` (see :func:`run_state`)."""


def discover(root: str | Path) -> list[Path]:
    """The run folders under ``root`` (``<suite>/<config>/seed<k>`` or ``trial<k>`` with an ``episodes.csv``), sorted.

    Raises:
        FileNotFoundError: ``root`` is missing or holds no run at all.
    """
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: runs folder does not exist; pass the folder holding <suite>/<algo>-<model>/seed<k>/")
    found = sorted(p.parent for p in root.glob("*/*/*/episodes.csv") if _SEED_DIR.match(p.parent.name))
    if not found:
        raise FileNotFoundError(f"{root}: no runs found; expected <suite>/<algo>-<model>/seed<k>/episodes.csv "
                                "(or trial<k>/) below it")
    return found


def read_run(run_dir: str | Path) -> pd.DataFrame:
    """Load and validate one run folder; the result carries the identifying columns.

    Raises:
        RunsError: a required column is missing, a value is not a number, or episodes repeat; the
            message names the file, the column and the row.
    """
    run_dir = Path(run_dir)
    meta = _read_meta(run_dir)
    csv = run_dir / "episodes.csv"
    df = read_csv(csv, REQUIRED_COLUMNS, text_columns=("eval_terminal",), writer="the trainer")
    numeric = [c for c in REQUIRED_COLUMNS if c != "eval_terminal"] + [c for c in OPTIONAL_NUMERIC if c in df.columns]
    check_numeric(df, csv, numeric, FINITE_COLUMNS)
    df["eval_terminal"] = df["eval_terminal"].fillna("").astype(str).str.strip().replace("", TIME_LIMIT)
    check_values(df, csv)
    if df["episode"].duplicated().any():
        dup = int(df.loc[df["episode"].duplicated(), "episode"].iloc[0])
        raise RunsError(f"{csv}: episode {dup} appears twice; each episode must have exactly one row")
    df = df.sort_values("episode", kind="stable").reset_index(drop=True)
    df["episode"] = df["episode"].astype(int)
    gaps = np.flatnonzero(np.diff(df["episode"].to_numpy()) != 1)
    if gaps.size:
        before, after = df["episode"].iloc[gaps[0]], df["episode"].iloc[gaps[0] + 1]
        raise RunsError(f"{csv}: episodes jump from {before} to {after}; each episode must have exactly one row")
    for key in reversed(ID_COLUMNS):
        df.insert(0, key, meta[key])
    return df


def load_runs(root: str | Path, lrs: dict[tuple[str, str], float] | None = None) -> Runs:
    """Load every run under ``root`` into one tidy table.

    Args:
        root: the runs folder (``data/runs`` in the pipeline).
        lrs: learning rate per ``(suite, config)``, used where ``run.json`` has none (from params).

    Returns:
        The table (sorted by suite, config, seed, episode) and loading notes.
    """

    frames, notes, seen, states = [], [], {}, []
    for run_dir in discover(root):
        df = read_run(run_dir)
        if df.empty:
            notes.append(f"{portable(run_dir)}: episodes.csv has no rows; run skipped")
            continue
        first = int(df["episode"].iloc[0])
        if frames and first != int(frames[0]["episode"].iloc[0]):
            raise RunsError(f"{run_dir / 'episodes.csv'}: starts at episode {first}, {seen[next(iter(seen))]} at "
                            f"episode {int(frames[0]['episode'].iloc[0])}; number every run's episodes alike")
        key = tuple(df[["suite", "config", "seed"]].iloc[0])
        if key in seen:
            raise RunsError(f"{run_dir} and {seen[key]} are both seed {key[-1]} of {key[1]}; keep one of them")
        seen[key] = run_dir
        if lrs and np.isnan(df["lr"].iloc[0]):
            df["lr"] = lrs.get((key[0], key[1]), np.nan)
        state = run_state(run_dir, len(df))
        if state["planned"] is not None and len(df) < state["planned"]:
            notes.append(f"{portable(run_dir)}: {len(df)} of {state['planned']} planned episodes (run incomplete)")
        states.append({"suite": key[0], "config": key[1], "seed": key[2]} | state)
        frames.append(df)
    if not frames:
        raise FileNotFoundError(f"{root}: every run is empty; train first (make reproduce)")
    table = pd.concat(frames, ignore_index=True).sort_values(["suite", "config", "seed", "episode"], kind="stable")
    return Runs(table.reset_index(drop=True), notes, pd.DataFrame(states))


def run_state(run_dir: Path, rows: int) -> dict:
    """How far a run got: ``rows`` loaded, ``planned`` episodes and ``status`` from ``run.json``, and ``complete``.

    A run is complete when its status is ``complete`` (or absent, for runs written before the trainer recorded
    one) and it has at least the planned number of rows (when a plan is recorded).
    """
    path = run_dir / "run.json"
    meta = _read_json_object(path)
    planned = _meta_number(meta, "episodes", path, whole=True, default=None)
    status = str(meta.get("status", COMPLETE))
    complete = status == COMPLETE and (planned is None or rows >= planned)
    return {"rows": rows, "planned": planned, "status": status, "complete": complete}


def read_csv(csv: Path, required: tuple[str, ...], text_columns: tuple[str, ...], writer: str) -> pd.DataFrame:
    """Read ``csv`` (empty cells as missing, ``text_columns`` as text) and check it has the ``required`` columns.

    Raises:
        RunsError: the file is not a readable CSV or lacks a column; the message names the file.
    """
    try:
        df = pd.read_csv(csv, keep_default_na=False, na_values=[""], dtype=dict.fromkeys(text_columns, str))
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise RunsError(f"{csv}: is not a readable CSV ({str(exc).splitlines()[0]}); rewrite it or remove it") from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise RunsError(f"{csv}: missing column(s) {', '.join(missing)}; {writer} must write {', '.join(required)}")
    return df


def check_numeric(df: pd.DataFrame, csv: Path, numeric: list[str], finite: tuple[str, ...]) -> None:
    """Convert the ``numeric`` columns in place, stopping at the first cell that is not a number.

    Cells of the ``finite`` columns must be finite numbers; the others may be empty but never text.

    Raises:
        RunsError: naming the file, the column, the row (1-based, header not counted) and the value.
    """
    for col in numeric:
        values = pd.to_numeric(df[col], errors="coerce")
        if col in finite:
            bad = ~np.isfinite(values.to_numpy(float))
        else:  # diagnostics may be empty (e.g. no value loss for REINFORCE) but never text
            bad = (values.isna() & df[col].notna()).to_numpy()
        if bad.any():
            row = int(np.flatnonzero(bad)[0])
            raise RunsError(f"{csv}: column {col} row {row + 1}: {df[col].iloc[row]!r} is not a finite number; "
                            "fix or remove the row")
        df[col] = values


def check_values(df: pd.DataFrame, csv: Path) -> None:
    """Whole episode numbers, values in :data:`VALUE_RANGES` and known terminal causes (after :func:`check_numeric`).

    Raises:
        RunsError: naming the file, the column, the row (1-based, header not counted) and the value.
    """
    def refuse(col: str, rows: np.ndarray, what: str) -> None:
        if rows.size:
            value = df[col].iloc[rows[0]]
            value = value.item() if isinstance(value, np.generic) else value  # 2.5, not np.float64(2.5)
            raise RunsError(f"{csv}: column {col} row {rows[0] + 1}: {value!r} {what}; fix or remove the row")

    episode = df["episode"].to_numpy(float)
    refuse("episode", np.flatnonzero(episode != np.floor(episode)), "is not a whole number")
    for col, (lo, hi) in VALUE_RANGES.items():
        values = df[col].to_numpy(float)
        refuse(col, np.flatnonzero((values < lo) | (values > hi)), f"is outside [{lo:g}, {hi:g}]")
    refuse("eval_terminal", np.flatnonzero(~df["eval_terminal"].isin(TERMINAL_CAUSES).to_numpy()),
           f"is not a terminal cause the environments record ({', '.join(TERMINAL_CAUSES)})")


def _read_meta(run_dir: Path) -> dict:
    """Identifying values of a run: ``run.json`` where present, else the folder names."""
    config, suite = run_dir.parent.name, run_dir.parent.parent.name
    algo, sep, model = config.partition("-")
    kind, number = _SEED_DIR.match(run_dir.name).groups()
    seed = int(number)  # a trial slot's number stands in for the seed only when run.json has none
    meta = {"suite": suite, "config": config, "algo": algo, "model": model, "seed": seed, "env_id": suite, "lr": np.nan}
    path = run_dir / "run.json"
    if path.exists():
        data = _read_json_object(path)
        for key in ("algo", "model", "seed") if kind == "seed" else ("algo", "model"):
            if key in data and str(data[key]) != str(meta[key]):
                raise RunsError(f"{path}: {key}={data[key]!r} contradicts the folder name {run_dir}; "
                                "move the run to the folder of its configuration")
        meta["seed"] = _meta_number(data, "seed", path, whole=True, default=seed)
        meta["env_id"] = str(data.get("env_id", suite))
        meta["lr"] = _meta_number(data, "lr", path, whole=False, default=np.nan)
    if not sep or not algo or not model:
        raise RunsError(f"{run_dir.parent}: folder name must be <algo>-<model> (e.g. ppo-cnn)")
    return meta


def _meta_number(data: dict, key: str, path: Path, whole: bool, default: object) -> object:
    """``data[key]`` as a number (``whole``: an integer; 4.5 episodes is an error, not 4), or ``default`` if absent.

    Raises:
        RunsError: the value is not a (whole, finite) number; the message names the file and the key.
    """
    value = data.get(key)
    if value is None:
        return default
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise RunsError(f"{path}: {key}={str(value)[:80]!r} is not a {'whole ' if whole else ''}number; "
                        "fix the value or remove the run")
    if whole and value != int(value):
        raise RunsError(f"{path}: {key}={value!r} is not a whole number; fix the value or remove the run")
    return int(value) if whole else float(value)


def _read_json_object(path: Path) -> dict:
    """The object in ``run.json``; an empty one when the file is missing.

    Raises:
        RunsError: the file is not valid JSON or holds something other than an object.
    """
    if not path.exists():
        return {}
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise RunsError(f"{path}: is not valid JSON ({exc}); rewrite it or remove the run") from None
    if not isinstance(data, dict):
        raise RunsError(f"{path}: must hold a JSON object with algo, model, lr, seed, env_id, episodes")
    return data
