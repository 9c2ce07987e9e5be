"""The protocol (paper Algorithm 1): train one episode, evaluate one, write a row; checkpoint; resume."""

from __future__ import annotations

import contextlib
import copy
import signal
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from avlib import io as avio
from avlib import seeding
from avlib.algos import ALGORITHMS, algorithm_class
from avlib.algos.base import TrainingDiverged
from avlib.train import checkpoint, records
from avlib.train.build import build_collector, build_learner
from avlib.train.collect import EpisodeStats
from avlib.train.envs import portable_env_kwargs
from avlib.train.evaluate import evaluate_episode
from avlib.train.lock import RunLock
from avlib.train.spec import RunSpec


def authors_algorithms() -> list[str]:
    """The registered algorithms with a reading under ``protocol.rows: authors``."""
    return [name for name in ALGORITHMS if algorithm_class(name).authors_rows is not None]


def resolve_device(device: str) -> torch.device:
    """``auto`` -> CUDA when present, else CPU; ``cpu`` / ``cuda`` as asked (``cuda`` must exist)."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device not in ("cpu", "cuda"):
        raise ValueError(f"--device {device!r} is not allowed; choose auto, cpu or cuda")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available; use --device cpu or auto")
    return torch.device(device)


COLLECTOR_SNAPSHOT = "collector_snapshot"
"""Key of the collector's own snapshot in :meth:`Trainer._snapshot` (never written to a checkpoint)."""

PROGRESS_LINE_EVERY_S = 300.0
"""With ``progress="lines"``, an episode's end also prints a line once this long has passed since the last one. A
checkpoint always prints one; on its own that leaves slow runs silent for long (a Racecar ResNet50 episode takes
~7 min on a CPU core, ten of them over an hour)."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run; its checkpoint holds the last completed episode (the message says which)."""


class Trainer:
    """One run in its own folder: builds everything from a :class:`RunSpec` and runs the protocol.

    The trainer holds the folder's lock (:class:`~avlib.train.lock.RunLock`) from construction until :meth:`run`
    ends, removes the temporary files a killed writer left, and never overwrites results its checkpoint does not
    hold.

    Args:
        spec: the run.
        out_dir: run folder (``episodes.csv``, ``run.json`` and, unless ``checkpoint_path`` is given, ``checkpoint.pt``).
        device: ``auto``, ``cpu`` or ``cuda``.
        resume: continue from the checkpoint when there is one.
        checkpoint_path: where the checkpoint lives (default ``out_dir/checkpoint.pt``); the pipeline keeps it
            outside the run folder, so the run folder holds only the small results it commits.

    Raises:
        RunFolderBusy: another live process is writing ``out_dir``.
        UnusableCheckpoint: resuming, the checkpoint is damaged or was written with other settings.
        ValueError: ``out_dir`` holds a run and ``resume`` is off, or results its checkpoint lacks.
    """

    def __init__(self, spec: RunSpec, out_dir: str | Path, device: str = "auto", resume: bool = False,
                 checkpoint_path: str | Path | None = None) -> None:
        self.spec, self.out = spec, Path(out_dir)
        self.device = resolve_device(device)
        self.csv_path, self.meta_path = self.out / "episodes.csv", self.out / "run.json"
        self.ckpt_path = Path(checkpoint_path) if checkpoint_path else self.out / "checkpoint.pt"
        self.factory, self.algo = build_learner(spec, self.device)  # before the lock: bad settings write nothing
        if spec.protocol.rows == "authors" and self.algo.authors_rows is None:
            raise ValueError(f"protocol.rows: authors has no reading for {spec.algo} (the authors ran "
                             f"{', '.join(sorted(authors_algorithms()))}); use rows: evaluation")
        self.columns = records.columns(self.algo.diagnostics)
        self.rows: list[dict[str, Any]] = []
        self.episode, self.env_steps, self.elapsed = 0, 0, 0.0
        self._saved_episode = -1  # the episode checkpoint.pt holds (none yet)
        self.sittings: list[dict[str, Any]] = []  # earlier ones come back with the checkpoint
        self.lock = RunLock(self.out)
        try:
            avio.remove_temporaries(self.out)
            if self.ckpt_path.parent != self.out:
                avio.remove_temporaries(self.ckpt_path.parent)
            restored = self._open(resume)
            self.sittings.append(records.sitting(self.episode + 1, str(self.device)))
            self.collector = build_collector(spec, self.factory, self.algo, self.device)
        except BaseException:
            self.lock.release()
            raise
        try:
            self.collector.load_state_dict(restored)  # a carried rollout or a replay buffer continues after a resume
        except ValueError as exc:
            self.collector.envs.close()
            self.lock.release()
            raise checkpoint.UnusableCheckpoint(f"{self.ckpt_path}: {exc}; {checkpoint.DAMAGED}") from None
        self._last = self._snapshot()

    def _open(self, resume: bool) -> dict[str, Any]:
        """Check the folder and restore its checkpoint when resuming; returns the checkpoint (empty when none)."""
        has_ckpt = self.ckpt_path.exists()
        if not resume and (has_ckpt or self.csv_path.exists()):
            raise ValueError(f"{self.out}: already holds a run; pass --resume to continue it or choose another --out")
        state = checkpoint.load(self.ckpt_path, self.device) if resume and has_ckpt else None
        if state:
            self._check_settings(state)
        held = len(state["rows"]) if state else 0
        if records.count_rows(self.csv_path) > held:
            raise ValueError(f"{self.csv_path}: holds {records.count_rows(self.csv_path)} episodes but "
                             f"{'its checkpoint only ' + str(held) if state else 'checkpoint.pt is missing, so none'} "
                             f"can be resumed; move the run folder aside (or restore its checkpoint.pt) and train again")
        if state:
            self._restore(state)
        return state or {}

    def _state(self) -> dict[str, Any]:
        return {"spec": self.spec.to_data(), "episode": self.episode, "env_steps": self.env_steps,
                "updates": self.algo.updates, "elapsed": self.elapsed, "rows": self.rows, "sittings": self.sittings,
                **{key: target.state_dict() for key, target in self.algo.state_targets().items()},
                "rng": seeding.rng_state()}

    def _snapshot(self) -> dict[str, Any]:
        """A copy of the state now (an episode boundary), safe from the training that goes on after it.

        The collector's share is its own snapshot (:meth:`_save` turns it into checkpoint keys): a replay buffer
        marks the boundary instead of copying gigabytes at every episode end.
        """
        state = self._state()
        rows = state.pop("rows")
        # Rows are never changed once appended.
        return {**copy.deepcopy(state), "rows": list(rows), COLLECTOR_SNAPSHOT: self.collector.snapshot()}

    def _check_settings(self, state: dict[str, Any]) -> None:
        """Refuse a checkpoint written with other settings than :attr:`spec` (the budget aside)."""
        # Read back through the schema: keys added since the checkpoint was written take their defaults.
        mine, theirs = self.spec.to_data(), RunSpec.from_data(state["spec"]).to_data()
        theirs["env_kwargs"] = portable_env_kwargs(theirs["env_kwargs"])  # checkpoints before relative trace paths
        mine.pop("episodes"), theirs.pop("episodes")  # a resume may extend the budget, nothing else
        if mine != theirs:
            diff = sorted(k for k in mine if mine[k] != theirs.get(k))
            raise checkpoint.UnusableCheckpoint(f"{self.ckpt_path}: was written by a run with different settings "
                                                f"({', '.join(diff)}); resume with the same parameters or choose "
                                                f"another --out")

    def _restore(self, state: dict[str, Any]) -> None:
        try:
            for key, target in self.algo.state_targets().items():
                if key not in state:
                    raise ValueError(f"key {key!r} is missing")
                checkpoint.load_into(target, state[key])
        except ValueError as exc:
            raise checkpoint.UnusableCheckpoint(f"{self.ckpt_path}: {exc}") from None
        self.algo.updates = state["updates"]
        self.episode, self.env_steps, self.elapsed = state["episode"], state["env_steps"], state["elapsed"]
        self.rows = list(state["rows"])
        self.sittings = list(state.get("sittings", []))
        self._saved_episode = self.episode
        seeding.set_rng_state(state["rng"])  # last: building the policy above drew from the streams

    def run(self, progress: bool | str = True) -> Path:
        """Train until ``spec.episodes``; returns the path of ``episodes.csv``. Releases the folder's lock.

        ``progress``: ``True`` a tqdm bar, ``"lines"`` one plain line per checkpoint (:func:`progress_line`, for
        logs and pipeline consoles; when episodes are slow, also one at least every :data:`PROGRESS_LINE_EVERY_S`),
        ``False`` nothing.

        Raises:
            TrainingDiverged: a NaN/inf loss, gradient, parameter or action; ``checkpoint.pt`` and
                ``episodes.csv`` keep the last good state.
            TrainingInterrupted: Ctrl-C; the checkpoint holds the last completed episode, ``run.json`` says
                ``interrupted``.
            OutputError: the folder is read-only or the disk is full; the previous checkpoint and CSV are intact.
        """
        try:
            self._run(progress)
        except TrainingDiverged as exc:
            self._write_meta("diverged", error=str(exc))
            raise
        except KeyboardInterrupt:
            self._interrupted()
        except avio.OutputError as exc:
            with contextlib.suppress(avio.OutputError):  # the disk may be too full for this too
                self._write_meta("failed", error=str(exc))
            raise
        finally:
            self.collector.envs.close()
            self.lock.release()
        self._write_meta("complete")
        return self.csv_path

    def _run(self, progress: bool | str) -> None:
        # tqdm.auto only for a bar: in a notebook kernel without widgets importing it warns (stray output in logs).
        from tqdm import tqdm

        if progress is True:
            from tqdm.auto import tqdm

        self._write_meta("running")
        if progress == "lines" and self.episode:
            print(f"resumed from {self.ckpt_path} at episode {self.episode} of {self.spec.episodes}", flush=True)
        if self.episode == 0:
            self._save(self._last)
        else:  # a kill between the checkpoint's and the CSV's rename leaves the CSV behind; the checkpoint rules
            records.write_csv(self.csv_path, self.rows, self.columns)
        start = time.perf_counter() - self.elapsed
        last_line = time.perf_counter()
        with tqdm(total=self.spec.episodes, initial=self.episode, disable=progress is not True, unit="ep",
                  desc=f"{self.spec.algo}-{self.spec.model} seed {self.spec.seed}") as bar:
            while self.episode < self.spec.episodes:
                row = self._episode()
                self.elapsed = time.perf_counter() - start
                row["wall_s"] = self.elapsed
                self.rows.append(row)
                self.episode += 1
                self._last = self._snapshot()
                bar.update(1)
                bar.set_postfix(eval_return=f"{row['eval_return']:.1f}", steps=self.env_steps)
                checkpointed = (self.episode % self.spec.protocol.checkpoint_every == 0
                                or self.episode == self.spec.episodes)
                if checkpointed:
                    self._save(self._last)
                    self._write_meta("running")  # progress and timings of what the checkpoint holds
                if progress == "lines" and (checkpointed or time.perf_counter() - last_line >= PROGRESS_LINE_EVERY_S):
                    print(progress_line(self.spec, self.episode, self.elapsed, self.env_steps, row), flush=True)
                    last_line = time.perf_counter()

    def _interrupted(self) -> None:
        """Checkpoint the last completed episode (Ctrl-C again is ignored meanwhile), mark the run, and stop."""
        with _sigint_ignored():
            if self._last["episode"] != self._saved_episode:
                self._save(self._last)
            self.episode, self.env_steps, self.elapsed = (self._last[k] for k in ("episode", "env_steps", "elapsed"))
            self._write_meta("interrupted")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                # Async workers the Ctrl-C reached may be mid-step, exiting, or gone: a graceful close would wait on
                # their pipes (possibly for ever). Nothing of theirs is needed any more (the checkpoint holds the
                # last episode boundary), so terminate them.
                self.collector.envs.close(terminate=True)
        raise TrainingInterrupted(f"interrupted; {self.ckpt_path} holds episode {self.episode} of "
                                  f"{self.spec.episodes}") from None

    def _episode(self) -> dict[str, Any]:
        """One row: train, then evaluate as ``protocol.rows`` says."""
        protocol = self.spec.protocol
        reading = self.algo.authors_rows if protocol.rows == "authors" else None
        if reading is not None and reading.per == "update":
            stats = self.collector.run_update(self.episode)
            return self._row(stats, self._evaluate(protocol.test_episodes, sampled=True))
        if reading is None:
            stats = self.collector.run_episode(self.episode)
            return self._row(stats, self._evaluate(protocol.eval_episodes, sampled=False))
        if reading.skip_first and self.episode == 0:  # its first training episode writes no row
            self.env_steps += self.collector.run_episode(0).steps
        stats = self.collector.run_episode(self.episode + reading.skip_first)
        logged = [{**e, "return": e["return"] + reading.offset} for e in stats.finished]
        return self._row(stats, (logged, 0.0))

    def _evaluate(self, count: int, sampled: bool) -> tuple[list[dict[str, Any]], float]:
        """``count`` episodes of the current policy, each on a fresh environment with its evaluation seed: its mean
        action, or (``sampled``) the algorithm's sampled one. Returns their results and the time they took."""
        t0 = time.perf_counter()
        protocol = self.spec.protocol
        act = (lambda obs: self.algo.act(obs)[0]) if sampled else None
        evals = [evaluate_episode(self.factory, self.algo.policy,
                                  seeding.eval_seed(self.spec.seed, self.episode, protocol.eval_seed_offset, k, count),
                                  self.device, act=act)
                 for k in range(count)]
        return evals, time.perf_counter() - t0

    def _row(self, stats: EpisodeStats, evaluated: tuple[list[dict[str, Any]], float]) -> dict[str, Any]:
        """The ``episodes.csv`` row of a training stretch (``stats``) and the episodes its ``eval_*`` columns
        summarise (with the time they took)."""
        self.env_steps += stats.steps
        evals, eval_s = evaluated
        row: dict[str, Any] = {
            "episode": self.episode + 1,
            "train_return": float(np.mean(stats.returns)) if stats.returns else float("nan"),
            "train_steps": stats.steps,
            "train_episodes": len(stats.returns), "eval_return": float(np.mean([e["return"] for e in evals])),
            "eval_steps": float(np.mean([e["steps"] for e in evals])) if len(evals) > 1 else evals[0]["steps"],
            "eval_completion": float(np.mean([e["completion"] for e in evals])),
            "eval_terminal": "|".join(e["terminal"] for e in evals),
            "eval_distance_m": float(np.mean([e["distance_m"] for e in evals])), "env_steps": self.env_steps,
            "updates": self.algo.updates, "train_s": stats.collect_s + stats.update_s, "eval_s": eval_s}
        for key in self.algo.diagnostics:
            values = stats.diagnostics.get(key)
            row[key] = float(np.mean(values)) if values else None
        return row

    def _save(self, snapshot: dict[str, Any]) -> None:
        state = {k: v for k, v in snapshot.items() if k != COLLECTOR_SNAPSHOT}
        state.update(self.collector.snapshot_state(snapshot[COLLECTOR_SNAPSHOT]))
        # Checkpoint first: it holds the rows, and a resume rewrites the CSV from it.
        checkpoint.save(self.ckpt_path, state)
        records.write_csv(self.csv_path, state["rows"], self.columns)
        self._saved_episode = state["episode"]

    def _write_meta(self, status: str, error: str | None = None) -> None:
        spec = self.spec.to_data()
        # The identifying keys at top level too, where the analysis reads them.
        meta = {"status": status, "episodes_done": self.episode,
                **{k: spec[k] for k in ("algo", "model", "seed", "env_id", "lr", "episodes")}, "spec": spec,
                "device": str(self.device), "environment": self.sittings[-1]["environment"],
                "sittings": self.sittings,
                "timings": {"wall_s": self.elapsed, "env_steps": self.env_steps,
                            "env_steps_per_s": self.env_steps / self.elapsed if self.elapsed else None}}
        if error:
            meta["error"] = error
        avio.write_json(self.meta_path, meta)


def progress_line(spec: RunSpec, episode: int, elapsed: float, env_steps: int, row: dict[str, Any]) -> str:
    """``ppo-cnn seed 0: episode 40/250, eval return 88.2, 4520 env steps, 12.3 steps/s, ETA 25 min``.

    The ETA extrapolates this run's own mean time per episode (episodes lengthen as a policy improves, so it
    tends to be optimistic early on).
    """
    left = (spec.episodes - episode) * elapsed / episode if episode else float("nan")
    rate = env_steps / elapsed if elapsed else float("nan")
    return (f"{spec.algo}-{spec.model} seed {spec.seed}: episode {episode}/{spec.episodes}, eval return "
            f"{row['eval_return']:.1f}, {env_steps} env steps, {rate:.1f} steps/s, ETA {format_duration(left)}")


def format_duration(seconds: float) -> str:
    """``42 s``, ``25 min``, ``3.4 h`` (``?`` when unknown)."""
    if seconds != seconds:  # NaN
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.0f} min" if seconds < 5400 else f"{seconds / 3600:.1f} h"


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore Ctrl-C inside the block (main thread only; elsewhere signals never arrive anyway)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def train(spec: RunSpec, out_dir: str | Path, device: str = "auto", resume: bool = False, progress: bool | str = True,
          checkpoint_path: str | Path | None = None) -> Path:
    """Run (or resume) one training run; returns the path of its ``episodes.csv`` (see :class:`Trainer`)."""
    return Trainer(spec, out_dir, device=device, resume=resume, checkpoint_path=checkpoint_path).run(progress=progress)
