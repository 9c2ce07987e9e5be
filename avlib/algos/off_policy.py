"""The off-policy family (SAC, TD3, DDPG): Q(s, a) critics on the image encoders, target networks with Polyak
averaging, and updates on minibatches from a replay buffer (:class:`avlib.train.collect_replay.ReplayCollector`).

Episode ends are split as in the on-policy family: a transition that terminated has no value after it, one cut by
a time limit bootstraps from the critics at its final observation.
"""

from __future__ import annotations

from typing import Any, ClassVar

import torch
from torch.nn import functional as F

from avlib.algos.base import Algorithm
from avlib.algos.replay_buffer import ReplayBatch
from avlib.models.actor_q import ActorQ, create_actor_q

DIAGNOSTICS = ("critic_loss", "actor_loss", "q_mean", "grad_norm", "alpha", "entropy")
"""The off-policy family's ``episodes.csv`` diagnostics (means over the episode's gradient steps; ``grad_norm`` is
the critic's, ``alpha`` and ``entropy`` are SAC's)."""


class OptimizerSet:
    """Several optimizers checkpointed as one (``state_dict`` keyed by name)."""

    def __init__(self, optimizers: dict[str, torch.optim.Optimizer]) -> None:
        self.optimizers = optimizers

    def state_dict(self) -> dict[str, Any]:
        return {name: opt.state_dict() for name, opt in self.optimizers.items()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if set(state) != set(self.optimizers):
            raise ValueError(f"optimizers {sorted(state)} do not match {sorted(self.optimizers)}")
        for name, opt in self.optimizers.items():
            opt.load_state_dict(state[name])


class OffPolicyAlgorithm(Algorithm):
    """Holds the :class:`~avlib.models.actor_q.ActorQ` networks and the actor's and critics' Adam optimizers.

    Subclasses set ``name``, ``n_critics``, ``stochastic`` and implement :meth:`act` and :meth:`update`.
    """

    collector: ClassVar[str] = "replay"
    diagnostics: ClassVar[tuple[str, ...]] = DIAGNOSTICS
    n_critics: ClassVar[int] = 2
    stochastic: ClassVar[bool] = False

    @classmethod
    def build_networks(cls, model: str, obs_space: Any, act_space: Any, models_cfg: Any, cfg: Any) -> ActorQ:
        """Actor and Q heads on ``model``'s encoder, with targets."""
        return create_actor_q(model, obs_space, act_space, models_cfg, cls.n_critics, cls.stochastic)

    def __init__(self, policy: ActorQ, cfg: Any, lr: float, clip_grad: bool = True) -> None:
        super().__init__(policy, cfg, lr, clip_grad)
        self.actor_optimizer = torch.optim.Adam(policy.actor.parameters(), lr=lr, fused=True)
        self.critic_optimizer = torch.optim.Adam(policy.critic_parameters(), lr=lr, fused=True)
        self.optimizers = OptimizerSet({"actor": self.actor_optimizer, "critic": self.critic_optimizer})

    def state_targets(self) -> dict[str, Any]:
        """The networks (targets included) and the optimizers."""
        return {"policy": self.policy, "optimizer": self.optimizers}

    def critic_step(self, batch: ReplayBatch, next_q: torch.Tensor) -> dict[str, float]:
        """Regress every Q head on ``r + gamma * (1 - terminated) * next_q`` (the sum of their MSEs)."""
        with torch.no_grad():
            target = batch.rewards + self.cfg.gamma * (1.0 - batch.terminated) * next_q
        q = self.policy.q_values(self.policy.features(batch.obs), batch.actions)
        loss = sum(F.mse_loss(q_i, target) for q_i in q)
        norm = self.optimize(self.critic_optimizer, self.policy.critic_parameters(), loss, self.cfg.max_grad_norm)
        return {"critic_loss": loss.item(), "q_mean": q.mean().item(), "grad_norm": norm}

    def actor_step(self, loss: torch.Tensor) -> float:
        """Step the actor on ``loss``; the critics' gradients it left behind are dropped."""
        self.optimize(self.actor_optimizer, self.policy.actor.parameters(), loss, self.cfg.max_grad_norm)
        self.critic_optimizer.zero_grad(set_to_none=True)
        return loss.item()

    def detached_features(self, obs: torch.Tensor) -> torch.Tensor:
        """Encoder features the actor learns from (no gradient reaches the encoder)."""
        with torch.no_grad():
            return self.policy.features(obs)
