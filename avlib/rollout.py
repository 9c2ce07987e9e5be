"""Replay a trained policy from its run folder: evaluation videos and interactive exploration.

A run folder is self-describing: ``checkpoint.pt`` holds the run's spec (environment id and arguments,
network and its settings) next to the weights, so a policy can be rebuilt and driven without the
``params.yaml`` that trained it. Checkpoints load with ``weights_only=True`` (data, never code). Where the
checkpoint is not on the machine (a fresh clone), the ``policy.safetensors`` a run ships with its final policy
and spec (:mod:`avlib.train.weights`) is driven instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from avlib import paths
from avlib.envs import tasks


@dataclass
class Rollout:
    """One evaluation episode of a trained policy (mean action), with its rendered frames."""

    frames: list[np.ndarray]
    total_reward: float
    steps: int
    terminal: str
    completion: float


def load_policy(run_dir: str | Path, render_mode: str | None = None,
                env_id: str | None = None) -> tuple[Any, Any, dict[str, Any]]:
    """Rebuild the environment and the trained policy of a run.

    A checkpoint is data from wherever the run folder came from, so its spec may name only avlib's registered
    environments (never Gymnasium's ``module:id`` form, which imports ``module``), its policy may not exceed
    :data:`avlib.train.build.MAX_CHECKPOINT_PARAMS` parameters, and every key is checked before use.

    Args:
        run_dir: a run folder, a checkpoint file or a ``policy.safetensors`` (see :func:`policy_file`).
        render_mode: passed to ``gymnasium.make``.
        env_id: make this environment instead of the checkpoint's: the caller's own choice, so it may be any id,
            ``module:id`` included (e.g. a test environment).

    Returns:
        ``(env, policy, spec)``: a fresh environment (with the run's time limit), the policy in eval mode on CPU,
        and the run's spec as plain data.

    Raises:
        FileNotFoundError: neither the run's checkpoint nor its ``policy.safetensors`` is there.
        ValueError: the checkpoint is damaged, names another environment, a missing trace or too large a policy
            (one line naming the file).
    """
    import torch

    from avlib.train import checkpoint, weights
    from avlib.train.spec import RunSpec

    path = policy_file(run_dir)
    if path.suffix == ".safetensors":  # the final policy the run ships (avlib.train.weights)
        spec_data, policy_weights = weights.read_policy(path)
    else:
        state = checkpoint.load(path, torch.device("cpu"))
        spec_data, policy_weights = state["spec"], state["policy"]
    try:
        spec = RunSpec.from_data(spec_data)
        env, policy = _rebuild(spec, policy_weights, env_id, render_mode)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return env, policy, spec_data


def policy_file(run_dir: str | Path) -> Path:
    """Where a run's final policy is read from: its checkpoint (:func:`checkpoint_file`) when it is on this machine,
    else the ``policy.safetensors`` the run ships (or ``run_dir`` itself, such a file).

    Raises:
        FileNotFoundError: neither is there (the message says which files were looked for).
    """
    run = Path(run_dir)
    ckpt = checkpoint_file(run)
    shipped = run if run.suffix == ".safetensors" else run / paths.RUN_WEIGHTS
    for path in (ckpt, shipped):
        if path.is_file():
            return path
    raise FileNotFoundError(f"{run}: no trained policy (neither {ckpt} nor {shipped}); train the run first")


def checkpoint_file(run: str | Path) -> Path:
    """The checkpoint of ``run``: the file itself, ``run/checkpoint.pt`` (``avlib train``), or for a pipeline run
    folder under ``data/runs`` its checkpoint under ``data/checkpoints``."""

    run = Path(run)
    if run.is_file() or (run / "checkpoint.pt").is_file():
        return run if run.is_file() else run / "checkpoint.pt"
    try:
        return paths.pipeline_checkpoint(run)
    except ValueError:
        return run / "checkpoint.pt"


def _rebuild(spec: Any, weights: dict[str, Any], env_id: str | None, render_mode: str | None) -> tuple[Any, Any]:
    """The environment and the policy with ``weights`` of a checked spec (errors name what in it is wrong)."""
    import torch

    from avlib.train import checkpoint
    from avlib.train.build import MAX_CHECKPOINT_PARAMS, build_policy
    from avlib.train.envs import make_env, missing_traces

    if env_id is None and tasks.of_environment(spec.env_id) is None:
        raise ValueError(f"spec.env_id {spec.env_id!r} is not an avlib environment (one of "
                         f"{', '.join(tasks.environments())}); pass env_id= to load_policy to make it anyway")
    missing = missing_traces(spec.env_kwargs)
    if missing:
        raise ValueError(f"the trace {missing[0]} of spec.env_kwargs.trace_paths is missing; put the trace there "
                         f"(paths under the project are relative to its root, see AVLIB_ROOT)")
    env = make_env(env_id or spec.env_id, spec.env_kwargs, spec.max_episode_steps, render_mode=render_mode)
    try:
        policy = build_policy(spec, env.observation_space, env.action_space, torch.device("cpu"), MAX_CHECKPOINT_PARAMS)
        checkpoint.load_into(policy, weights)
    except BaseException:
        env.close()
        raise
    policy.eval()
    return env, policy


def rollout(run_dir: str | Path, seed: int, max_frames: int = 600, frame_every: int = 2,
            env_id: str | None = None) -> Rollout:
    """Drive one episode with the run's final policy (mean action), keeping every ``frame_every``-th rendered frame.

    Args:
        run_dir: a run folder, or a checkpoint file (see :func:`checkpoint_file`).
        seed: the episode's reset seed (use an evaluation seed, disjoint from training seeds).
        max_frames: stop keeping frames after this many (the episode still runs to its end).
        frame_every: keep one frame in this many (a 30 fps episode at 2 gives a 15 fps video).
        env_id: the caller's environment instead of the checkpoint's (see :func:`load_policy`).
    """
    import torch

    from avlib.train.evaluate import drive_episode

    env, policy, _ = load_policy(run_dir, render_mode="rgb_array", env_id=env_id)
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
