"""DDPG (Lillicrap et al. 2016) in the form TD3's authors benchmarked it against: one critic, Gaussian exploration,
actor and targets updated at every gradient step, no target-policy smoothing."""

from __future__ import annotations

from typing import Any, ClassVar

from avlib.algos.td3 import TD3
from avlib.models.actor_q import ActorQ


class DDPG(TD3):
    """TD3 without its three fixes: a single critic, no delay, no smoothing."""

    name: ClassVar[str] = "ddpg"
    n_critics: ClassVar[int] = 1

    def __init__(self, policy: ActorQ, cfg: Any, lr: float, clip_grad: bool = True) -> None:
        super(TD3, self).__init__(policy, cfg, lr, clip_grad)
        self.policy_delay, self.smoothing = 1, (0.0, 0.0)
