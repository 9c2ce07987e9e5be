"""Rollout memory (the paper's Memory class): what Algorithm 1 keeps per step for the update."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class Batch:
    """One update's data, flattened over (steps, workers) and on the training device."""

    obs: torch.Tensor
    """``(B, H, W, C)`` uint8 observations."""
    actions: torch.Tensor
    """``(B, A)`` sampled actions (normalized space, before clipping to the env's bounds)."""
    logp: torch.Tensor
    """``(B,)`` log-probabilities under the policy that collected them."""
    values: torch.Tensor
    """``(B,)`` critic values at collection time."""
    advantages: torch.Tensor
    """``(B,)`` the algorithm's advantage (REINFORCE: the discounted return)."""
    returns: torch.Tensor
    """``(B,)`` the critic's targets."""
    rollout: dict[str, np.ndarray] | None = None
    """``(T, N)`` ``rewards``, ``terminated``, ``truncated`` and ``final_values`` of the rollout, for an algorithm
    that recomputes its targets with a newer critic (:func:`target_arrays`)."""
    last_obs: torch.Tensor | None = None
    """``(N, H, W, C)`` the observations the rollout stopped in (what its last row bootstraps from)."""

    def __len__(self) -> int:
        return int(self.obs.shape[0])


class RolloutBuffer:
    """Per-step storage between updates; observations stay uint8 on the device they were collected on."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        """Drop everything collected so far."""
        self.obs: list[torch.Tensor] = []
        self.actions: list[torch.Tensor] = []
        self.logp: list[torch.Tensor] = []
        self.values: list[np.ndarray] = []
        self.rewards: list[np.ndarray] = []
        self.terminated: list[np.ndarray] = []
        self.truncated: list[np.ndarray] = []
        self.final_values: list[np.ndarray] = []

    def __len__(self) -> int:
        return len(self.rewards)

    def add(self, obs: torch.Tensor, actions: torch.Tensor, logp: torch.Tensor, values: np.ndarray, rewards: np.ndarray,
            terminated: np.ndarray, truncated: np.ndarray, final_values: np.ndarray) -> None:
        """Store one vector step; ``final_values`` is ``V(final obs)`` where a worker's episode was truncated."""
        self.obs.append(obs)
        self.actions.append(actions)
        self.logp.append(logp)
        self.values.append(values)
        self.rewards.append(rewards)
        self.terminated.append(terminated)
        self.truncated.append(truncated)
        self.final_values.append(final_values)

    def cut(self, running: np.ndarray, values: np.ndarray) -> None:
        """End the episodes of the ``running`` workers at the last stored step as truncations valued ``values``."""
        self.truncated[-1] = self.truncated[-1] | running
        self.final_values[-1] = np.where(running, values, self.final_values[-1])

    def state_dict(self) -> dict[str, torch.Tensor]:
        """Everything stored, as tensors (for a checkpoint; empty when nothing is stored)."""
        if not len(self):
            return {}
        arrays = {"values": self.values, "rewards": self.rewards, "terminated": self.terminated,
                  "truncated": self.truncated, "final_values": self.final_values}
        state = {k: torch.stack(getattr(self, k)).cpu() for k in ("obs", "actions", "logp")}
        return state | {k: torch.from_numpy(np.stack(v)) for k, v in arrays.items()}

    def load_state_dict(self, state: dict[str, torch.Tensor], device: torch.device) -> None:
        """Restore what :meth:`state_dict` returned (tensors back on ``device``, arrays as numpy)."""
        self.clear()
        if not state:
            return
        for key in ("obs", "actions", "logp"):
            setattr(self, key, list(state[key].to(device).unbind(0)))
        for key in ("values", "rewards", "terminated", "truncated", "final_values"):
            setattr(self, key, list(state[key].numpy()))

    def arrays(self, last_values: np.ndarray) -> dict[str, np.ndarray]:
        """``(T, N)`` float64 arrays for :mod:`avlib.algos.returns` (see :func:`target_arrays`)."""
        return target_arrays(np.stack(self.values), last_values, self.steps())

    def steps(self) -> dict[str, np.ndarray]:
        """``(T, N)`` ``rewards``, ``terminated``, ``truncated`` and ``final_values`` as stored."""
        return {k: np.stack(getattr(self, k)) for k in ("rewards", "terminated", "truncated", "final_values")}

    def batch(self, advantages: np.ndarray, returns: np.ndarray, device: torch.device,
              last_obs: torch.Tensor | None = None) -> Batch:
        """Flatten everything (step-major) into a :class:`Batch` on ``device`` (with the rollout's step arrays and
        ``last_obs``, the observations it stopped in)."""
        def flat(x: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(x.reshape(-1), dtype=torch.float32, device=device)

        return Batch(obs=torch.cat(self.obs).to(device), actions=torch.cat(self.actions).to(device),
                     logp=torch.cat(self.logp).to(device), values=flat(np.stack(self.values)),
                     advantages=flat(advantages), returns=flat(returns), rollout=self.steps(),
                     last_obs=None if last_obs is None else last_obs.to(device))


def target_arrays(values: np.ndarray, last_values: np.ndarray, steps: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``(T, N)`` float64 ``rewards``, ``values``, ``next_values``, ``terminated`` and ``ends`` of a rollout.

    ``next_values[t]`` is ``V(s_{t+1})``: the next row's value inside an episode, ``final_values`` after a
    truncation, and ``last_values`` (the state the rollout stopped in) after the last row.

    Args:
        values: ``(T, N)`` ``V(s_t)``.
        last_values: ``(N,)`` the value of the state the rollout stopped in.
        steps: what :meth:`RolloutBuffer.steps` returns.
    """
    values = np.asarray(values, dtype=np.float64)
    terminated = steps["terminated"].astype(np.float64)
    truncated = steps["truncated"].astype(np.float64)
    ends = np.maximum(terminated, truncated)
    following = np.concatenate([values[1:], np.asarray(last_values, dtype=np.float64)[None]])
    next_values = np.where(truncated > 0, steps["final_values"].astype(np.float64), following)
    return {"rewards": steps["rewards"].astype(np.float64), "values": values, "next_values": next_values,
            "terminated": terminated, "ends": ends}


def subset(batch: Batch, index: torch.Tensor) -> Batch:
    """The rows ``index`` of ``batch`` (its per-step tensors; the rollout arrays, shaped by step and worker, are
    dropped)."""
    return Batch(obs=batch.obs[index], actions=batch.actions[index], logp=batch.logp[index],
                 values=batch.values[index], advantages=batch.advantages[index], returns=batch.returns[index])
