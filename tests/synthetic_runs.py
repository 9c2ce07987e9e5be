"""Synthetic run folders in the trainer's format, for tests and for trying the analysis without training.

The curves are made up (a saturating learning curve plus autocorrelated noise), never presented as
results: ``run.json`` carries ``"synthetic": true``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from avlib.io import atomic_open, write_text

VISTA_CAUSES = ("out_of_lane", "max_rotation", "crash", "route_end")


def synthetic_curve(episodes: int, rng: np.random.Generator, start: float, end: float, noise: float) -> np.ndarray:
    """A saturating curve from ``start`` to ``end`` with AR(1) noise (coefficient 0.6), clipped at 0."""
    t = np.arange(episodes)
    base = start + (end - start) * (1 - np.exp(-t / max(episodes / 4, 1)))
    eps = np.zeros(episodes)
    shocks = rng.normal(0, noise, episodes)
    for i in range(episodes):  # AR(1): each episode's policy resembles the last one
        eps[i] = (0.6 * eps[i - 1] if i else 0.0) + shocks[i]
    return np.maximum(base + eps, 0.0)


def write_run(run_dir: Path, eval_return: np.ndarray, rng: np.random.Generator, *, algo: str, model: str, seed: int,
              lr: float, env_id: str, max_return: float = 300.0, distance: bool = True) -> Path:
    """Write ``episodes.csv`` and ``run.json`` for one run with the given eval-return curve."""
    n = len(eval_return)
    completion = np.clip(eval_return / max_return, 0, 1)
    causes = np.where(completion >= 1, "route_end", rng.choice(VISTA_CAUSES[:3], size=n)).astype(object)
    causes[rng.random(n) < 0.1] = ""  # a few truncated evaluations (time limit)
    df = pd.DataFrame({
        "episode": np.arange(n), "train_return": eval_return * rng.uniform(0.8, 1.0, n),
        "train_steps": (eval_return + 10).astype(int), "eval_return": eval_return,
        "eval_steps": (eval_return + 10).astype(int), "eval_completion": completion, "eval_terminal": causes,
        "env_steps": np.cumsum((eval_return + 10).astype(int)), "wall_s": np.cumsum(rng.uniform(1, 2, n)),
        "policy_loss": rng.normal(0, 1, n), "value_loss": rng.uniform(0, 1, n), "entropy": rng.uniform(0.5, 1, n),
        "grad_norm": rng.uniform(0, 2, n),
    })
    if distance:
        df["eval_distance_m"] = completion * 500.0
    run_dir.mkdir(parents=True, exist_ok=True)
    with atomic_open(run_dir / "episodes.csv") as fh:
        df.to_csv(fh, index=False)
    meta = {"algo": algo, "model": model, "lr": lr, "seed": seed, "env_id": env_id, "episodes": n, "synthetic": True}
    write_text(run_dir / "run.json", json.dumps(meta, indent=2) + "\n")
    return run_dir


PAPER_LIKE = {
    ("vista", "reinforce-cnn"): (5e-5, 20.0, 40.0), ("vista", "a2c-cnn"): (5e-5, 40.0, 160.0),
    ("vista", "ppo-cnn"): (5e-5, 100.0, 150.0), ("vista", "a2c-vit"): (5e-6, 40.0, 45.0),
    ("vista", "ppo-vit"): (5e-6, 30.0, 110.0), ("racecar", "a2c-resnet50"): (5e-5, 10.0, 25.0),
}
"""(learning rate, start, end) of made-up curves shaped roughly like the paper's description."""


def write_synthetic_runs(root: str | Path, episodes: int = 60, seeds: tuple[int, ...] = (0, 1, 2, 3),
                         configs: dict[tuple[str, str], tuple[float, float, float]] | None = None,
                         seed: int = 0, noise: float = 20.0) -> list[Path]:
    """Write one synthetic run per (suite, config, seed) under ``root``; deterministic for ``seed``."""
    rng = np.random.default_rng(seed)
    dirs = []
    env_ids = {"vista": "avlib/VistaLaneObstacle-v0", "racecar": "avlib/RacecarLane-v0"}
    for (suite, config), (lr, start, end) in (configs or PAPER_LIKE).items():
        algo, _, model = config.partition("-")
        for k in seeds:
            curve = synthetic_curve(episodes, rng, start, end, noise)
            dirs.append(write_run(Path(root) / suite / config / f"seed{k}", curve, rng, algo=algo, model=model, seed=k,
                                  lr=lr, env_id=env_ids.get(suite, suite)))
    return dirs
