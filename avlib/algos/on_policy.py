"""The on-policy family (REINFORCE, A2C, PPO): a Gaussian actor-critic, rollouts collected by the current policy,
one Adam optimizer, and targets computed from the rollout."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch
from torch.nn import functional as F

from avlib.algos.base import Algorithm
from avlib.algos.buffer import Batch, RolloutBuffer
from avlib.algos.returns import gae
from avlib.models.policy import ActorCritic, log_prob_entropy

DIAGNOSTICS = ("policy_loss", "value_loss", "entropy", "grad_norm", "approx_kl", "clip_frac")
"""The on-policy family's ``episodes.csv`` diagnostics, one set for all three so their tables stack (an algorithm
leaves what it does not compute empty: REINFORCE has no value loss, only PPO a KL and clip fraction)."""


def critic_loss(kind: str, values: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """The critic's loss ``kind`` (``mse`` or ``smooth_l1``, the settings' ``value_loss``), a mean over the batch."""
    if kind == "smooth_l1":
        return F.smooth_l1_loss(values, targets)
    return F.mse_loss(values, targets)


class OnPolicyAlgorithm(Algorithm):
    """Holds the policy and its Adam optimizer.

    Subclasses set ``name``, ``uses_critic`` and implement :meth:`update`; ``n_steps`` (steps per worker
    between updates, ``None`` = only at episode end) and ``num_envs`` tell the collector when to call it.
    """

    collector: ClassVar[str] = "rollout"
    diagnostics: ClassVar[tuple[str, ...]] = DIAGNOSTICS
    uses_critic: ClassVar[bool] = True

    def __init__(self, policy: ActorCritic, cfg: Any, lr: float, clip_grad: bool = True) -> None:
        super().__init__(policy, cfg, lr, clip_grad)
        # Fused: one kernel for all parameters instead of a Python loop of small ops (same Adam, same state).
        self.optimizer = torch.optim.Adam(policy.parameters(), lr=lr, fused=True)
        self.n_steps: int | None = getattr(cfg, "n_steps", None)
        self.carries_rollouts: bool = getattr(cfg, "episode_end", "update") == "carry" and self.n_steps is not None
        """A protocol episode's end keeps the rollout for the next update instead of updating on it."""

    def state_targets(self) -> dict[str, Any]:
        """The policy and its optimizer."""
        return {"policy": self.policy, "optimizer": self.optimizer}

    def act(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(action, logp, value)``: an action sampled from the Gaussian, its log-probability and the state value."""
        with torch.no_grad():
            mu, sigma, value = self.policy(obs)
            action = mu + sigma * torch.randn_like(mu)
            logp, _ = log_prob_entropy(mu, sigma, action)
        return action, logp, value

    def values(self, obs: torch.Tensor) -> torch.Tensor:
        """The critic's state values."""
        with torch.no_grad():
            return self.policy(obs)[2]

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
        """One optimizer step on the policy (see :meth:`Algorithm.optimize`); returns the gradient norm."""
        norm = self.optimize(self.optimizer, self.policy.parameters(), loss, self.cfg.max_grad_norm)
        self.updates += 1
        return norm
