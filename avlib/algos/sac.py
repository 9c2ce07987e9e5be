"""SAC (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and Applications"): a tanh-squashed Gaussian actor,
clipped double-Q critics and an automatically tuned entropy temperature."""

from __future__ import annotations

import math
from typing import Any, ClassVar

import torch
from torch import nn

from avlib.algos.off_policy import OffPolicyAlgorithm
from avlib.algos.replay_buffer import ReplayBatch
from avlib.models.actor_q import ActorQ


class Temperature(nn.Module):
    """The entropy temperature, learnt as ``log alpha``."""

    def __init__(self, alpha: float) -> None:
        super().__init__()
        self.log_alpha = nn.Parameter(torch.tensor(math.log(alpha)))

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.detach().exp()


class SAC(OffPolicyAlgorithm):
    """Per gradient step: the critics, then the actor, then (``autotune``) the temperature, then the targets."""

    name: ClassVar[str] = "sac"
    stochastic: ClassVar[bool] = True

    def __init__(self, policy: ActorQ, cfg: Any, lr: float, clip_grad: bool = True) -> None:
        super().__init__(policy, cfg, lr, clip_grad)
        self.temperature = Temperature(cfg.alpha).to(next(policy.parameters()).device)
        self.target_entropy = -float(policy.action_dim) if cfg.target_entropy is None else cfg.target_entropy
        if cfg.autotune:
            alpha_lr = lr if cfg.alpha_lr is None else cfg.alpha_lr
            self.optimizers.optimizers["alpha"] = torch.optim.Adam(self.temperature.parameters(), lr=alpha_lr)

    def state_targets(self) -> dict[str, Any]:
        """The networks, the optimizers and the temperature."""
        return {**super().state_targets(), "algorithm": self.temperature}

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """An action sampled from the squashed Gaussian."""
        with torch.no_grad():
            return self.policy.sample(self.policy.features(obs))[0]

    def update(self, batch: ReplayBatch) -> dict[str, float]:
        """One gradient step of each part (SAC paper, Algorithm 1)."""
        alpha = self.temperature.alpha
        with torch.no_grad():
            next_action, next_logp = self.policy.sample(self.policy.features(batch.next_obs))
            next_q = self.policy.q_values(self.policy.features(batch.next_obs, target=True), next_action, target=True)
            next_q = next_q.min(0).values - alpha * next_logp
        stats = self.critic_step(batch, next_q)
        features = self.detached_features(batch.obs)
        action, logp = self.policy.sample(features)
        q_pi = self.policy.q_values(features, action).min(0).values
        stats["actor_loss"] = self.actor_step((alpha * logp - q_pi).mean())
        if self.cfg.autotune:
            alpha_loss = -(self.temperature.log_alpha * (logp.detach() + self.target_entropy)).mean()
            self.optimize(self.optimizers.optimizers["alpha"], self.temperature.parameters(), alpha_loss,
                          self.cfg.max_grad_norm)
        self.policy.soft_update(self.cfg.tau)
        self.updates += 1
        return {**stats, "alpha": float(alpha), "entropy": -logp.mean().item()}
