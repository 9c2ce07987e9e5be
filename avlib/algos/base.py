"""What every algorithm shares: the optimizer step with gradient clipping and divergence checks.

The trainer (:mod:`avlib.train`) owns the loop of Algorithm 1; an algorithm owns only its targets
(:meth:`Algorithm.targets`) and its update (:meth:`Algorithm.update`) — SB3's template-method split.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from avlib.algos.buffer import Batch, RolloutBuffer
from avlib.algos.returns import gae
from avlib.models.policy import ActorCritic, log_prob_entropy


class TrainingDiverged(ValueError):
    """A loss, gradient or parameter became NaN/inf; the run stops and keeps its last good checkpoint."""


class Algorithm:
    """Base class: holds the policy and its Adam optimizer.

    Subclasses set ``name``, ``uses_critic`` and implement :meth:`update`; ``n_steps`` (steps per worker
    between updates, ``None`` = only at episode end) and ``num_envs`` tell the trainer when to call it.
    """

    name = "base"
    uses_critic = True

    def __init__(self, policy: ActorCritic, cfg: Any, lr: float, clip_grad: bool = True) -> None:
        self.policy = policy
        self.cfg = cfg
        self.clip_grad = clip_grad
        """Clip the gradient norm at ``cfg.max_grad_norm`` (the paper: only for the AC-ViT)."""
        # Fused: one kernel for all parameters instead of a Python loop of small ops (same Adam, same state).
        self.optimizer = torch.optim.Adam(policy.parameters(), lr=lr, fused=True)
        self.n_steps: int | None = getattr(cfg, "n_steps", None)
        self.num_envs: int = getattr(cfg, "num_envs", 1)
        self.carries_rollouts: bool = getattr(cfg, "episode_end", "update") == "carry" and self.n_steps is not None
        """A protocol episode's end keeps the rollout for the next update instead of updating on it."""
        self.updates = 0

    def targets(self, buffer: RolloutBuffer, last_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(advantages, returns)`` of the buffered rollout; actor-critic default: GAE."""
        a = buffer.arrays(last_values)
        return gae(a["rewards"], a["values"], a["next_values"], a["terminated"], a["ends"], self.cfg.gamma,
                   self.cfg.gae_lambda)

    def update(self, batch: Batch) -> dict[str, float]:
        """One update on ``batch``; returns diagnostics (``policy_loss``, ``value_loss``, ``entropy``, ...)."""
        raise NotImplementedError

    def evaluate_actions(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(log_prob, entropy, value)`` of stored actions under the current policy."""
        mu, sigma, value = self.policy(obs)
        logp, entropy = log_prob_entropy(mu, sigma, actions)
        return logp, entropy, value

    def step(self, loss: torch.Tensor | None = None) -> float:
        """Backpropagate ``loss`` (unless gradients are already accumulated), clip, check, and step.

        Returns:
            The gradient norm (before clipping, when the algorithm clips).

        Raises:
            TrainingDiverged: the loss or gradient norm is not finite (checked before the parameters change), or
                a parameter is not finite after the step.
        """
        if loss is not None:
            self._check(loss.item(), "loss")
            loss.backward()
        params = [p for p in self.policy.parameters() if p.grad is not None]
        if self.clip_grad:
            norm = float(torch.nn.utils.clip_grad_norm_(params, self.cfg.max_grad_norm))
        else:
            norm = float(torch.nn.utils.get_total_norm([p.grad for p in params]))
        self._check(norm, "gradient norm")
        self.optimizer.step()
        self.optimizer.zero_grad(set_to_none=True)
        self.updates += 1
        bad = [n for n, p in self.policy.named_parameters() if not torch.isfinite(p).all()]
        if bad:
            raise TrainingDiverged(f"{self.name}: parameter {bad[0]} became NaN/inf at update {self.updates}; lower the "
                                   f"learning rate or max_grad_norm (the last good checkpoint is kept)")
        return norm

    def _check(self, value: float, what: str) -> None:
        if not math.isfinite(value):
            raise TrainingDiverged(f"{self.name}: {what} is {value} at update {self.updates + 1}; lower the learning "
                                   f"rate or max_grad_norm (the last good checkpoint is kept)")
