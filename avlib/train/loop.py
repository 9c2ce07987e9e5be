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
from avlib.algos.base import TrainingDiverged
from avlib.train import checkpoint, records
from avlib.train.build import build_collector, build_learner
from avlib.train.collect import EpisodeStats
from avlib.train.envs import portable_env_kwargs
from avlib.train.evaluate import evaluate_episode
from avlib.train.lock import RunLock
from avlib.train.spec import RunSpec

DIAGNOSTICS = ("policy_loss", "value_loss", "entropy", "grad_norm", "approx_kl", "clip_frac")


def resolve_device(device: str) -> torch.device:
    """``auto`` -> CUDA when present, else CPU; ``cpu`` / ``cuda`` as asked (``cuda`` must exist)."""
    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if device not in ("cpu", "cuda"):
        raise ValueError(f"--device {device!r} is not allowed; choose auto, cpu or cuda")
    if device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda: no CUDA device is available; use --device cpu or auto")
    return torch.device(device)


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C stopped a run; its checkpoint holds the last completed episode (the message says which)."""


class Trainer:
    """One run in its own folder: builds everything from a :class:`RunSpec` and runs the protocol.

    The trainer holds the folder's lock (:class:`~avlib.train.lock.RunLock`) from construction until :meth:`run`
    ends, removes the temporary files a killed writer left, and never overwrites results its checkpoint does not
    hold.

    Args:
        spec: the run.
        out_dir: run folder (``episodes.csv``, ``run.json``, ``checkpoint.pt``).
        device: ``auto``, ``cpu`` or ``cuda``.
        resume: continue from ``out_dir/checkpoint.pt`` when there is one.

    Raises:
        RunFolderBusy: another live process is writing ``out_dir``.
        ValueError: ``out_dir`` holds a run and ``resume`` is off, or results its checkpoint lacks.
    """

    def __init__(self, spec: RunSpec, out_dir: str | Path, device: str = "auto", resume: bool = False) -> None:
        self.spec, self.out = spec, Path(out_dir)
        self.device = resolve_device(device)
        self.ckpt_path, self.csv_path, self.meta_path = (self.out / n for n in ("checkpoint.pt", "episodes.csv", "run.json"))
        self.factory, self.algo = build_learner(spec, self.device)  # before the lock: bad settings write nothing
        self.rows: list[dict[str, Any]] = []
        self.episode, self.env_steps, self.elapsed = 0, 0, 0.0
        self._saved_episode = -1  # the episode checkpoint.pt holds (none yet)
        self.lock = RunLock(self.out)
        try:
            avio.remove_temporaries(self.out)
            rollout = self._open(resume)
            self.collector = build_collector(spec, self.factory, self.algo, self.device)
        except BaseException:
            self.lock.release()
            raise
        self.collector.buffer.load_state_dict(rollout, self.device)  # a carried rollout continues after a resume
        self._last = self._snapshot()

    def _open(self, resume: bool) -> dict[str, torch.Tensor]:
        """Check the folder and restore its checkpoint when resuming; returns the carried rollout."""
        has_ckpt = self.ckpt_path.exists()
        if not resume and (has_ckpt or self.csv_path.exists()):
            raise ValueError(f"{self.out}: already holds a run; pass --resume to continue it or choose another --out")
        state = checkpoint.load(self.ckpt_path, self.device) if resume and has_ckpt else None
        held = len(state["rows"]) if state else 0
        if records.count_rows(self.csv_path) > held:
            raise ValueError(f"{self.csv_path}: holds {records.count_rows(self.csv_path)} episodes but "
                             f"{'its checkpoint only ' + str(held) if state else 'checkpoint.pt is missing, so none'} "
                             f"can be resumed; move the run folder aside (or restore its checkpoint.pt) and train again")
        return self._restore(state) if state else {}

    def _state(self) -> dict[str, Any]:
        return {"spec": self.spec.to_data(), "episode": self.episode, "env_steps": self.env_steps,
                "updates": self.algo.updates, "elapsed": self.elapsed, "rows": self.rows,
                "policy": self.algo.policy.state_dict(), "optimizer": self.algo.optimizer.state_dict(),
                "rollout": self.collector.buffer.state_dict(), "rng": seeding.rng_state()}

    def _snapshot(self) -> dict[str, Any]:
        """A copy of the state now (an episode boundary), safe from the training that goes on after it."""
        state = self._state()
        rows = state.pop("rows")
        return {**copy.deepcopy(state), "rows": list(rows)}  # rows are never changed once appended

    def _restore(self, state: dict[str, Any]) -> dict[str, torch.Tensor]:
        mine, theirs = self.spec.to_data(), dict(state["spec"])
        theirs["env_kwargs"] = portable_env_kwargs(theirs["env_kwargs"])  # checkpoints before relative trace paths
        mine.pop("episodes"), theirs.pop("episodes")  # a resume may extend the budget, nothing else
        if mine != theirs:
            diff = sorted(k for k in mine if mine[k] != theirs.get(k))
            raise ValueError(f"{self.ckpt_path}: was written by a run with different settings ({', '.join(diff)}); "
                             f"resume with the same parameters or choose another --out")
        try:
            checkpoint.load_into(self.algo.policy, state["policy"])
            checkpoint.load_into(self.algo.optimizer, state["optimizer"])
        except ValueError as exc:
            raise ValueError(f"{self.ckpt_path}: {exc}") from None
        self.algo.updates = state["updates"]
        self.episode, self.env_steps, self.elapsed = state["episode"], state["env_steps"], state["elapsed"]
        self.rows = list(state["rows"])
        self._saved_episode = self.episode
        seeding.set_rng_state(state["rng"])  # last: building the policy above drew from the streams
        return state.get("rollout", {})

    def run(self, progress: bool = True) -> Path:
        """Train until ``spec.episodes``; returns the path of ``episodes.csv``. Releases the folder's lock.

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

    def _run(self, progress: bool) -> None:
        from tqdm.auto import tqdm

        self._write_meta("running")
        if self.episode == 0:
            self._save(self._last)
        else:  # a kill between the checkpoint's and the CSV's rename leaves the CSV behind; the checkpoint rules
            records.write_csv(self.csv_path, self.rows)
        start = time.perf_counter() - self.elapsed
        with tqdm(total=self.spec.episodes, initial=self.episode, disable=not progress, unit="ep",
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
                if self.episode % self.spec.protocol.checkpoint_every == 0 or self.episode == self.spec.episodes:
                    self._save(self._last)
                    self._write_meta("running")  # progress and timings of what the checkpoint holds

    def _interrupted(self) -> None:
        """Checkpoint the last completed episode (Ctrl-C again is ignored meanwhile), mark the run, and stop."""
        with _sigint_ignored():
            if self._last["episode"] != self._saved_episode:
                self._save(self._last)
            self.episode, self.env_steps, self.elapsed = (self._last[k] for k in ("episode", "env_steps", "elapsed"))
            self._write_meta("interrupted")
            with warnings.catch_warnings():  # async workers may still be mid-step; closing them waits, quietly
                warnings.simplefilter("ignore")
                self.collector.envs.close()
        raise TrainingInterrupted(f"interrupted; {self.ckpt_path} holds episode {self.episode} of "
                                  f"{self.spec.episodes}") from None

    def _episode(self) -> dict[str, Any]:
        stats: EpisodeStats = self.collector.run_episode(self.episode)
        self.env_steps += stats.steps
        t0 = time.perf_counter()
        protocol = self.spec.protocol
        evals = [evaluate_episode(self.factory, self.algo.policy,
                                  seeding.eval_seed(self.spec.seed, self.episode, protocol.eval_seed_offset, k,
                                                    protocol.eval_episodes), self.device)
                 for k in range(protocol.eval_episodes)]
        row: dict[str, Any] = {
            "episode": self.episode + 1, "train_return": float(np.mean(stats.returns)), "train_steps": stats.steps,
            "train_episodes": len(stats.returns), "eval_return": float(np.mean([e["return"] for e in evals])),
            "eval_steps": float(np.mean([e["steps"] for e in evals])) if len(evals) > 1 else evals[0]["steps"],
            "eval_completion": float(np.mean([e["completion"] for e in evals])),
            "eval_terminal": "|".join(e["terminal"] for e in evals),
            "eval_distance_m": float(np.mean([e["distance_m"] for e in evals])), "env_steps": self.env_steps,
            "updates": self.algo.updates, "train_s": stats.collect_s + stats.update_s, "eval_s": time.perf_counter() - t0}
        for key in DIAGNOSTICS:
            values = stats.diagnostics.get(key)
            row[key] = float(np.mean(values)) if values else None
        return row

    def _save(self, state: dict[str, Any]) -> None:
        # Checkpoint first: it holds the rows, and a resume rewrites the CSV from it.
        checkpoint.save(self.ckpt_path, state)
        records.write_csv(self.csv_path, state["rows"])
        self._saved_episode = state["episode"]

    def _write_meta(self, status: str, error: str | None = None) -> None:
        spec = self.spec.to_data()
        # The identifying keys at top level too, where the analysis reads them.
        meta = {"status": status, "episodes_done": self.episode,
                **{k: spec[k] for k in ("algo", "model", "seed", "env_id", "lr", "episodes")}, "spec": spec,
                "device": str(self.device), "environment": records.environment_info(),
                "timings": {"wall_s": self.elapsed, "env_steps": self.env_steps,
                            "env_steps_per_s": self.env_steps / self.elapsed if self.elapsed else None}}
        if error:
            meta["error"] = error
        avio.write_json(self.meta_path, meta)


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


def train(spec: RunSpec, out_dir: str | Path, device: str = "auto", resume: bool = False, progress: bool = True) -> Path:
    """Run (or resume) one training run; returns the path of its ``episodes.csv``."""
    return Trainer(spec, out_dir, device=device, resume=resume).run(progress=progress)
