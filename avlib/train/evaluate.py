"""Line 17 of Algorithm 1: run the current policy's mean action on a fresh environment instance."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from avlib.train.envs import ActionScaler


def evaluate_episode(factory: Callable[[], Any], policy: torch.nn.Module, seed: int, device: torch.device,
                     act: Callable[[torch.Tensor], torch.Tensor] | None = None) -> dict[str, Any]:
    """One evaluation episode until termination or the time limit.

    The environment is built for this episode and closed after it (the paper's "new instance"), reset with
    an evaluation seed, and driven by the policy's ``mean_action`` (no exploration noise) unless ``act`` is given
    (see :func:`drive_episode`).

    Returns:
        See :func:`drive_episode`.
    """
    env = factory()
    try:
        return drive_episode(env, policy, seed, device, act=act)
    finally:
        env.close()


def drive_episode(env: Any, policy: torch.nn.Module, seed: int, device: torch.device,
                  observe: Callable[[Any, int], None] | None = None,
                  act: Callable[[torch.Tensor], torch.Tensor] | None = None) -> dict[str, Any]:
    """Drive ``env`` (reset with ``seed``) by ``policy.mean_action`` until termination or the time limit.

    Args:
        act: the actions for a batch of observations instead of ``policy.mean_action`` (e.g. the algorithm's
            sampled ones: the authors' A2C test episodes).
        observe: called as ``observe(env, step)`` before every step and once after the last one (``step`` then
            equals the episode length) — the hook evaluation videos record frames through.

    Returns:
        ``return``, ``steps``, ``completion`` (0..1 from ``info``, NaN when the env reports none),
        ``distance_m`` (``info["distance_m"]`` likewise) and
        ``terminal`` (``info["terminal"]``, else ``time_limit`` for a truncation, else ``done``).
    """
    policy.eval()
    act = act or policy.mean_action
    scaler = ActionScaler(env.action_space)
    obs, info = env.reset(seed=seed)
    total, steps = 0.0, 0
    while True:
        if observe is not None:
            observe(env, steps)
        with torch.no_grad():
            mu = act(torch.from_numpy(np.ascontiguousarray(obs)[None]).to(device))[0]
        obs, reward, terminated, truncated, info = env.step(scaler(mu.cpu().numpy()))
        total += float(reward)
        steps += 1
        if terminated or truncated:
            break
    if observe is not None:
        observe(env, steps)
    return episode_result(total, steps, terminated, truncated, info)


def episode_result(total: float, steps: int, terminated: bool, truncated: bool, info: dict[str, Any]) -> dict[str, Any]:
    """What an evaluation episode reports, from its return, length and last step (see :func:`drive_episode`)."""
    terminal = info.get("terminal") or ("time_limit" if truncated and not terminated else "done")
    completion, distance = info.get("completion"), info.get("distance_m")
    return {"return": total, "steps": steps, "completion": float("nan") if completion is None else float(completion),
            "distance_m": float("nan") if distance is None else float(distance), "terminal": str(terminal)}
