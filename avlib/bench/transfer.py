"""``avlib bench transfer RUN...``: policies trained in avlib, driven in the real VISTA (the sim-to-sim check).

Each run's final policy drives its mean action on the protocol's evaluation seeds
(:func:`avlib.seeding.eval_seed`) in avlib's ``avlib/VistaLaneObstacle-v0``, once per synthesis convention, and in
``avlib/VistaRealLaneObstacle-v0`` (VISTA 2.0.6, the ``make vista`` extra). One seed gives both envs the same trace,
start frame and obstacle place (the real-VISTA env makes avlib's draws); the real VISTA's views do not depend on
the convention, so it drives each seed once and is paired with both.

Files in ``--out`` (default ``bench/transfer``):

- ``episodes.csv``: one row per run, evaluation episode, synthesis and simulator (:data:`COLUMNS`), rewritten
  atomically after every episode, so an interrupted run continues where it stopped;
- ``settings.json``: what the rows were made with (synthesis conventions, each run's checkpoint digest); a
  rerun with other settings is refused rather than mixed in;
- ``summary.csv``, ``summary.md``: per run and convention, the mean return in each simulator and the paired
  difference (VISTA - avlib) with bootstrap CIs, and how often the two episodes end for the same reason;
- ``returns.png`` (and ``.pdf``): avlib's return against VISTA's, one point per episode, with the identity line.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from avlib import paths
from avlib.columns import REAL_SIMULATOR, TRANSFER_FILES
from avlib.envs import VISTA_OBSTACLE, VISTA_REAL_OBSTACLE
from avlib.envs.vista_real import compat
from avlib.io import write_json, write_text
from avlib.rollout import checkpoint_file, load_policy, policy_file
from avlib.seeding import eval_seed

CONVENTIONS = ("vista", "exact")
"""avlib's synthesis conventions (the env kwarg ``synthesis``), each evaluated on the avlib side."""
NO_CONVENTION = "-"
"""``synthesis`` of the real-VISTA rows: its own renderer, the same for every convention."""
COLUMNS = ["run", "seed", "episode", "eval_seed", "synthesis", "simulator", "return", "steps", "terminal",
           "lateral_abs_mean_m"]
"""``episodes.csv``: the run (folder as given, relative to the project when inside it), its training seed, the
evaluation episode (1-based) and its env seed, the convention, the simulator, the return, the length, the
terminal cause and the mean over steps of ``|info["lateral_m"]|`` (distance from the lane centre)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``avlib bench transfer``."""
    parser.add_argument("runs", nargs="+", type=Path, metavar="RUN",
                        help="run folders (or checkpoint files) of policies trained on avlib/VistaLaneObstacle-v0")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes per run (default: 10)")
    parser.add_argument("--against", choices=("vista",), default="vista",
                        help="the simulator to transfer to: the real VISTA 2.0.6 (make vista)")
    parser.add_argument("--synthesis", nargs="+", choices=CONVENTIONS, default=list(CONVENTIONS),
                        help="avlib's synthesis conventions to evaluate (default: both)")
    parser.add_argument("--out", type=Path, default=paths.BENCH / "transfer",
                        help="folder for episodes.csv, summary.* and returns.png (default: bench/transfer)")


def run(args: argparse.Namespace) -> int:
    """Drive every run's missing episodes, then write the summary and the figure (bad input raises one line)."""
    import torch

    if args.episodes < 1:
        raise ValueError("--episodes must be >= 1")
    runs = {run_label(r): r for r in args.runs}
    digests = {label: checkpoint(r) for label, r in runs.items()}  # every run is checked before anything runs
    usable, why = compat.available()
    if not usable:
        raise ValueError(f"--against vista: the real VISTA is not usable here ({why})")
    torch.set_num_threads(1)  # one core, as the other benchmarks
    transfer(runs, digests, args.out, args.episodes, tuple(dict.fromkeys(args.synthesis)))
    return 0


def run_label(run: Path) -> str:
    """The ``run`` column of a run folder: relative to the project root when inside it, else absolute."""
    absolute = Path(run).resolve()
    try:
        return absolute.relative_to(paths.ROOT).as_posix()
    except ValueError:
        return absolute.as_posix()


def checkpoint(run: Path) -> str:
    """The first 16 hex digits of the SHA-256 of ``run``'s final policy: its checkpoint, or where that is not on
    this machine the ``policy.safetensors`` it ships (:func:`avlib.rollout.policy_file`).

    Raises:
        FileNotFoundError: ``run`` has neither.
        ValueError: its ``run.json`` says training has not finished (the checkpoint is not the final policy).
    """
    if not Path(run).exists():
        raise FileNotFoundError(f"{run}: no such run folder; pass folders avlib train or the pipeline wrote")
    if not checkpoint_file(run).is_file() and not any((Path(run) / name).is_file()
                                                      for name in ("run.json", "episodes.csv", paths.RUN_WEIGHTS)):
        raise ValueError(f"{run}: is not a run folder (no run.json, episodes.csv or checkpoint); pass folders avlib "
                         f"train or the pipeline wrote, e.g. data/runs/vista/ppo-cnn/trial0")
    path = policy_file(run)  # its checkpoint, else the policy.safetensors it ships
    meta = Path(run) / "run.json"
    status = json.loads(meta.read_text()).get("status") if meta.is_file() else "complete"
    if status != "complete":
        raise ValueError(f"{run}: its training is {status}, not complete; the transfer check drives final policies")
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def transfer(runs: dict[str, Path], digests: dict[str, str], out: Path, episodes: int, conventions: Sequence[str],
             real_env_id: str = VISTA_REAL_OBSTACLE) -> list[Path]:
    """Drive the episodes ``out`` does not hold yet, then write the summary and the figure.

    Args:
        runs: ``{label: run folder}`` (see :func:`run_label`).
        digests: ``{label: checkpoint digest}`` (see :func:`checkpoint`), recorded in ``settings.json``.
        episodes: evaluation episodes per run.
        conventions: avlib's synthesis conventions to evaluate.
        real_env_id: the simulator transferred to (another env id stands in for VISTA in tests).

    Returns:
        The files written.
    """
    out = Path(out)
    table = EpisodeTable(out / TRANSFER_FILES["episodes"])
    record_settings(out, {"against": real_env_id, "synthesis": list(conventions)}, digests, table)
    plans = {label: missing(table, label, episodes, conventions) for label in runs}
    progress = Progress(sum(len(p) for p in plans.values()),
                        sum(e.simulator == REAL_SIMULATOR for p in plans.values() for e in p))
    for label, plan in plans.items():
        if plan:
            drive_run(label, runs[label], plan, table, progress, real_env_id)
    from avlib.bench.transfer_summary import write_results

    return write_results(table.frame(), out)


# -- what to drive ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Episode:
    """One episode to drive: a run's evaluation episode (1-based) in one simulator, with avlib's convention."""

    episode: int
    synthesis: str
    simulator: str

    def key(self, label: str) -> tuple[str, str, str, str]:
        """The episode's key in :class:`EpisodeTable` for run ``label``."""
        return label, str(self.episode), self.synthesis, self.simulator


def missing(table: EpisodeTable, label: str, episodes: int, conventions: Sequence[str]) -> list[Episode]:
    """The episodes of run ``label`` not in ``table``, in driving order: per episode avlib's conventions, then VISTA."""
    wanted = [e for k in range(1, episodes + 1)
              for e in (*(Episode(k, c, "avlib") for c in conventions), Episode(k, NO_CONVENTION, REAL_SIMULATOR))]
    return [e for e in wanted if e.key(label) not in table]


class EpisodeTable:
    """``episodes.csv`` as rows of strings (written back as read, so a resumed file equals an uninterrupted one)."""

    def __init__(self, path: Path) -> None:
        self.path, self.rows = path, []
        if path.is_file():
            with open(path, newline="") as fh:
                reader = csv.DictReader(fh)
                if reader.fieldnames != COLUMNS:
                    raise ValueError(f"{path}: not a transfer table (columns {reader.fieldnames}); use another --out")
                self.rows = list(reader)
        self._keys = {self._key(r) for r in self.rows}

    @staticmethod
    def _key(row: dict[str, str]) -> tuple[str, str, str, str]:
        return row["run"], row["episode"], row["synthesis"], row["simulator"]

    def __contains__(self, key: tuple[str, str, str, str]) -> bool:
        return key in self._keys

    def __len__(self) -> int:
        return len(self.rows)

    def add(self, row: dict[str, Any]) -> None:
        """Append ``row`` and rewrite the file atomically (floats as ``repr``, which reads back exactly)."""

        text = {k: repr(v) if isinstance(v, float) else str(v) for k, v in row.items()}
        self.rows.append(text)
        self._keys.add(self._key(text))
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(self.rows)
        write_text(self.path, buf.getvalue())

    def frame(self):
        """The rows as a DataFrame with numeric columns parsed."""
        import pandas as pd

        df = pd.DataFrame(self.rows, columns=COLUMNS)
        for column in ("seed", "episode", "eval_seed", "steps"):
            df[column] = df[column].astype(int)
        for column in ("return", "lateral_abs_mean_m"):
            df[column] = df[column].astype(float)
        return df


def record_settings(out: Path, settings: dict[str, Any], digests: dict[str, str], table: EpisodeTable) -> None:
    """Check ``out``'s rows were made with ``settings`` and the same checkpoints, then record the runs' digests.

    Raises:
        ValueError: ``out`` holds rows of other settings, of another checkpoint of a run, or without settings.
    """

    path = out / TRANSFER_FILES["settings"]
    old = json.loads(path.read_text()) if path.is_file() else None
    if old is None and len(table):
        raise ValueError(f"{table.path} has no {path.name} beside it (unknown settings); use another --out")
    old_runs = (old or {}).get("runs", {})
    if old is not None and {k: v for k, v in old.items() if k != "runs"} != settings:
        raise ValueError(f"{table.path} was made with other settings ({_settings_text(old)}, not "
                         f"{_settings_text(settings)}); use another --out or delete it")
    for label, digest in digests.items():
        if old_runs.get(label, digest) != digest:
            raise ValueError(f"{table.path} holds episodes of another checkpoint of {label} (digest {old_runs[label]}, "
                             f"now {digest}); use another --out or delete it")
    write_json(path, {**settings, "runs": {**old_runs, **digests}})


def _settings_text(settings: dict[str, Any]) -> str:
    return f"against {settings.get('against')}, synthesis {' '.join(settings.get('synthesis', []))}"


# -- driving ---------------------------------------------------------------------------------------------------
class LateralRecorder(gym.Wrapper):
    """Keeps ``|info["lateral_m"]|`` (the distance from the lane centre both VISTA envs report) of every step."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict]:
        self.offsets: list[float] = []
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.offsets.append(abs(float(info["lateral_m"])))
        return obs, reward, terminated, truncated, info


def drive_run(label: str, run: Path, plan: list[Episode], table: EpisodeTable, progress: Progress,
              real_env_id: str) -> None:
    """Drive ``plan`` with ``run``'s final policy, adding each episode's row to ``table`` as it ends."""

    env, policy, spec = load_policy(run)
    env.close()
    if spec["env_id"] != VISTA_OBSTACLE:
        raise ValueError(f"{run}: its policy was trained on {spec['env_id']}; the transfer check needs a "
                         f"{VISTA_OBSTACLE} policy")
    protocol, envs = spec["protocol"], {}
    try:
        for e in plan:
            if (e.simulator, e.synthesis) not in envs:
                envs[e.simulator, e.synthesis] = _make(spec, e, real_env_id)
            seed = eval_seed(spec["seed"], e.episode - 1, protocol["eval_seed_offset"], 0, protocol["eval_episodes"])
            t0 = time.perf_counter()
            result = drive(envs[e.simulator, e.synthesis], policy, seed)
            row = {"run": label, "seed": spec["seed"], "episode": e.episode, "eval_seed": seed, "synthesis": e.synthesis,
                   "simulator": e.simulator, **result}
            table.add(row)
            progress.done(row, time.perf_counter() - t0)
    finally:
        for made in envs.values():
            made.close()


def _make(spec: dict[str, Any], e: Episode, real_env_id: str) -> LateralRecorder:
    """The env of an episode: avlib's with its convention, or the real VISTA with the run's task settings."""
    from avlib.train.envs import make_env

    kwargs = dict(spec["env_kwargs"])
    if e.simulator == REAL_SIMULATOR:
        return LateralRecorder(make_env(real_env_id, kwargs, spec["max_episode_steps"]))
    return LateralRecorder(make_env(spec["env_id"], {**kwargs, "synthesis": e.synthesis}, spec["max_episode_steps"]))


def drive(env: LateralRecorder, policy: Any, seed: int) -> dict[str, Any]:
    """One evaluation episode (:func:`avlib.train.evaluate.drive_episode`): return, steps, terminal, mean |lateral|."""
    import torch

    from avlib.train.evaluate import drive_episode

    result = drive_episode(env, policy, seed, torch.device("cpu"))
    return {"return": float(result["return"]), "steps": int(result["steps"]), "terminal": result["terminal"],
            "lateral_abs_mean_m": float(np.mean(env.offsets))}


class Progress:
    """One line per episode, with an ETA from this invocation's mean time per avlib and per VISTA episode."""

    def __init__(self, total: int, real: int, emit: Callable[[str], None] | None = None) -> None:
        self.left = {"avlib": total - real, REAL_SIMULATOR: real}
        self.spent: dict[str, list[float]] = {"avlib": [], REAL_SIMULATOR: []}
        self.total, self.emit = total, emit or (lambda line: print(line, flush=True))

    def done(self, row: dict[str, Any], seconds: float) -> None:
        from avlib.train.loop import format_duration

        sim = row["simulator"]
        self.left[sim] -= 1
        self.spent[sim].append(seconds)
        eta = sum(n * (np.mean(self.spent[s]) if self.spent[s] else float("nan")) for s, n in self.left.items() if n)
        rate = f", {row['steps'] / seconds:.1f} steps/s" if seconds > 0 else ""
        name = "VISTA" if sim == REAL_SIMULATOR else f"avlib {row['synthesis']}"
        done = self.total - sum(self.left.values())
        self.emit(f"transfer {row['run']} episode {row['episode']} (seed {row['eval_seed']}) {name}: return "
                  f"{row['return']:.1f}, {row['steps']} steps, {row['terminal']}, |lateral| {row['lateral_abs_mean_m']:.2f} m "
                  f"({seconds:.1f} s{rate}); {done}/{self.total} episodes, ETA {format_duration(eta)}")
