"""TD3 (Fujimoto et al. 2018, "Addressing Function Approximation Error in Actor-Critic Methods"): a deterministic
tanh actor, clipped double-Q critics, target-policy smoothing and delayed actor and target updates."""

from __future__ import annotations

from typing import Any, ClassVar

import torch

from avlib.algos.off_policy import OffPolicyAlgorithm
from avlib.algos.replay_buffer import ReplayBatch
from avlib.models.actor_q import ActorQ


class TD3(OffPolicyAlgorithm):
    """Every gradient step trains the critics; every ``policy_delay``-th also the actor and the targets."""

    name: ClassVar[str] = "td3"

    def __init__(self, policy: ActorQ, cfg: Any, lr: float, clip_grad: bool = True) -> None:
        super().__init__(policy, cfg, lr, clip_grad)
        self.policy_delay: int = cfg.policy_delay
        self.smoothing: tuple[float, float] = (cfg.target_policy_noise, cfg.target_noise_clip)

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The actor's action plus Gaussian exploration noise, clipped to [-1, 1]."""
        with torch.no_grad():
            action = self.policy.deterministic(self.policy.features(obs))
            return (action + self.cfg.exploration_noise * torch.randn_like(action)).clamp(-1.0, 1.0)

    def update(self, batch: ReplayBatch) -> dict[str, float]:
        """Critics from the smoothed target policy's action; then, on schedule, actor and targets."""
        noise, noise_clip = self.smoothing
        with torch.no_grad():
            next_features = self.policy.features(batch.next_obs, target=True)
            next_action = self.policy.deterministic(next_features, target=True)
            if noise > 0:
                next_action = (next_action + (noise * torch.randn_like(next_action)).clamp(-noise_clip, noise_clip))
                next_action = next_action.clamp(-1.0, 1.0)
            next_q = self.policy.q_values(next_features, next_action, target=True).min(0).values
        stats = self.critic_step(batch, next_q)
        self.updates += 1
        if self.updates % self.policy_delay == 0:
            features = self.detached_features(batch.obs)
            q = self.policy.q_values(features, self.policy.deterministic(features))[0]
            stats["actor_loss"] = self.actor_step(-q.mean())
            self.policy.soft_update(self.cfg.tau)
        return stats
