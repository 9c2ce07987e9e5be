"""The protocol (paper Algorithm 1): train one episode, evaluate one, write a row; checkpoint; resume."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from avlib import io as avio
from avlib import seeding
from avlib.algos import create_algorithm
from avlib.algos.base import TrainingDiverged
from avlib.models import create_policy
from avlib.train import checkpoint, records
from avlib.train.collect import Collector, EpisodeStats
from avlib.train.envs import env_factory, make_vector_env, probe_spaces
from avlib.train.evaluate import evaluate_episode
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


class Trainer:
    """One run in its own folder: builds everything from a :class:`RunSpec` and runs the protocol.

    Args:
        spec: the run.
        out_dir: run folder (``episodes.csv``, ``run.json``, ``checkpoint.pt``).
        device: ``auto``, ``cpu`` or ``cuda``.
        resume: continue from ``out_dir/checkpoint.pt`` when there is one.
    """

    def __init__(self, spec: RunSpec, out_dir: str | Path, device: str = "auto", resume: bool = False) -> None:
        self.spec, self.out = spec, Path(out_dir)
        self.device = resolve_device(device)
        self.ckpt_path, self.csv_path, self.meta_path = (self.out / n for n in ("checkpoint.pt", "episodes.csv", "run.json"))
        if not resume and (self.ckpt_path.exists() or self.csv_path.exists()):
            raise ValueError(f"{self.out} already holds a run; pass --resume to continue it or choose another --out")
        seeding.seed_everything(spec.seed, spec.deterministic)
        self.factory = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)
        obs_space, act_space = probe_spaces(self.factory)
        policy = create_policy(spec.model, obs_space, act_space, spec.models).to(self.device)
        self.algo = create_algorithm(spec.algo, policy, spec.algos, spec.lr, spec.clip_grad)
        self.rows: list[dict[str, Any]] = []
        self.episode, self.env_steps, self.elapsed = 0, 0, 0.0
        self._rollout: dict[str, torch.Tensor] = {}
        if resume and self.ckpt_path.exists():
            self._restore(checkpoint.load(self.ckpt_path, self.device))
        mode = spec.algos.a2c.vector if spec.algo == "a2c" else "sync"
        self.envs = make_vector_env(self.factory, self.algo.num_envs, mode)
        self.collector = Collector(self.envs, self.algo, spec.seed, self.device)
        self.collector.buffer.load_state_dict(self._rollout, self.device)  # a carried rollout continues after a resume

    def _state(self) -> dict[str, Any]:
        return {"spec": self.spec.to_data(), "episode": self.episode, "env_steps": self.env_steps,
                "updates": self.algo.updates, "elapsed": self.elapsed, "rows": self.rows,
                "policy": self.algo.policy.state_dict(), "optimizer": self.algo.optimizer.state_dict(),
                "rollout": self.collector.buffer.state_dict(), "rng": seeding.rng_state()}

    def _restore(self, state: dict[str, Any]) -> None:
        mine, theirs = dict(self.spec.to_data()), dict(state["spec"])
        mine.pop("episodes"), theirs.pop("episodes")  # a resume may extend the budget, nothing else
        if mine != theirs:
            diff = sorted(k for k in mine if mine[k] != theirs.get(k))
            raise ValueError(f"{self.ckpt_path}: was written by a run with different settings ({', '.join(diff)}); "
                             f"resume with the same parameters or choose another --out")
        self.algo.policy.load_state_dict(state["policy"])
        self.algo.optimizer.load_state_dict(state["optimizer"])
        self.algo.updates = state["updates"]
        self.episode, self.env_steps, self.elapsed = state["episode"], state["env_steps"], state["elapsed"]
        self.rows = list(state["rows"])
        self._rollout = state.get("rollout", {})
        seeding.set_rng_state(state["rng"])  # last: building the policy above drew from the streams

    def run(self, progress: bool = True) -> Path:
        """Train until ``spec.episodes``; returns the path of ``episodes.csv``.

        Raises:
            TrainingDiverged: a NaN/inf loss, gradient, parameter or action; ``checkpoint.pt`` and
                ``episodes.csv`` keep the last good state.
        """
        from tqdm.auto import tqdm

        self._write_meta("running")
        if self.episode == 0:
            self._save()
        else:  # a kill between the checkpoint's and the CSV's rename leaves the CSV behind; the checkpoint rules
            records.write_csv(self.csv_path, self.rows)
        start = time.perf_counter() - self.elapsed
        bar = tqdm(total=self.spec.episodes, initial=self.episode, disable=not progress, unit="ep",
                   desc=f"{self.spec.algo}-{self.spec.model} seed {self.spec.seed}")
        try:
            while self.episode < self.spec.episodes:
                row = self._episode()
                self.elapsed = time.perf_counter() - start
                row["wall_s"] = self.elapsed
                self.rows.append(row)
                self.episode += 1
                bar.update(1)
                bar.set_postfix(eval_return=f"{row['eval_return']:.1f}", steps=self.env_steps)
                if self.episode % self.spec.protocol.checkpoint_every == 0 or self.episode == self.spec.episodes:
                    self._save()
                    self._write_meta("running")  # progress and timings of what the checkpoint holds
        except TrainingDiverged as exc:
            self._write_meta("diverged", error=str(exc))
            raise
        finally:
            bar.close()
            self.envs.close()
        self._write_meta("complete")
        return self.csv_path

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

    def _save(self) -> None:
        # Checkpoint first: it holds the rows, and a resume rewrites the CSV from it.
        checkpoint.save(self.ckpt_path, self._state())
        records.write_csv(self.csv_path, self.rows)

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


def train(spec: RunSpec, out_dir: str | Path, device: str = "auto", resume: bool = False, progress: bool = True) -> Path:
    """Run (or resume) one training run; returns the path of its ``episodes.csv``."""
    return Trainer(spec, out_dir, device=device, resume=resume).run(progress=progress)
