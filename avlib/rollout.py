"""Replay a trained policy from its run folder: evaluation videos and interactive exploration.

A run folder is self-describing: ``checkpoint.pt`` holds the run's spec (environment id and arguments,
network and its settings) next to the weights, so a policy can be rebuilt and driven without the
``params.yaml`` that trained it. Checkpoints load with ``weights_only=True`` (data, never code).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass
class Rollout:
    """One evaluation episode of a trained policy (mean action), with its rendered frames."""

    frames: list[np.ndarray]
    total_reward: float
    steps: int
    terminal: str
    completion: float


def load_policy(run_dir: str | Path, render_mode: str | None = None) -> tuple[Any, Any, dict[str, Any]]:
    """Rebuild the environment and the trained policy of a run.

    Returns:
        ``(env, policy, spec)``: a fresh environment (with the run's time limit), the policy in eval mode on CPU,
        and the run's spec as plain data.

    Raises:
        FileNotFoundError: the folder holds no ``checkpoint.pt``.
    """
    import torch

    import avlib  # noqa: F401 - registers the environments
    from avlib.models import create_policy
    from avlib.models.config import ModelsConfig
    from avlib.schema import from_data
    from avlib.train import checkpoint
    from avlib.train.envs import make_env

    path = Path(run_dir) / "checkpoint.pt"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no checkpoint; train the run first (avlib train ... --out {run_dir})")
    state = checkpoint.load(path, torch.device("cpu"))
    spec = state["spec"]
    env = make_env(spec["env_id"], spec["env_kwargs"], spec["max_episode_steps"], render_mode=render_mode)
    models = from_data(ModelsConfig, {spec["model"]: spec["model_config"], **spec["policy_head"]}, "models")
    policy = create_policy(spec["model"], env.observation_space, env.action_space, models)
    policy.load_state_dict(state["policy"])
    policy.eval()
    return env, policy, spec


def rollout(run_dir: str | Path, seed: int, max_frames: int = 600, frame_every: int = 2) -> Rollout:
    """Drive one episode with the run's final policy (mean action), keeping every ``frame_every``-th rendered frame.

    Args:
        run_dir: a run folder with ``checkpoint.pt``.
        seed: the episode's reset seed (use an evaluation seed, disjoint from training seeds).
        max_frames: stop keeping frames after this many (the episode still runs to its end).
        frame_every: keep one frame in this many (a 30 fps episode at 2 gives a 15 fps video).
    """
    import torch

    from avlib.train.evaluate import drive_episode

    env, policy, _ = load_policy(run_dir, render_mode="rgb_array")
    frames: list[np.ndarray] = []
    kept = [-1]  # the step of the last kept frame

    def keep(env: Any, step: int) -> None:
        if step % frame_every == 0 and len(frames) < max_frames:
            frames.append(np.asarray(env.render()))
            kept[0] = step

    try:
        episode = drive_episode(env, policy, seed, torch.device("cpu"), observe=keep)
        if kept[0] != episode["steps"]:  # the video always ends on the final state
            frames.append(np.asarray(env.render()))
    finally:
        env.close()
    return Rollout(frames, episode["return"], episode["steps"], episode["terminal"], episode["completion"])
