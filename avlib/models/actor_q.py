"""The off-policy networks: an image encoder shared by an actor head and Q(s, a) critic heads, with target copies.

The encoder learns through the critics' loss only; the actor reads its features detached (the design of SAC-AE,
Yarats et al. 2019, and DrQ, Yarats et al. 2021, for SAC from pixels): one encoder backward pass per gradient step
instead of two, and an actor that cannot drag the representation towards over-estimated actions. The targets
(encoder, critics and, for the deterministic actors of TD3/DDPG, the actor) follow by Polyak averaging.
"""

from __future__ import annotations

import copy
import math

import torch
from torch import nn
from torch.nn import functional as F

from avlib.models import NETWORKS, check_action_space
from avlib.models.config import PRECISIONS
from avlib.models.layers import linear, mlp

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0
"""Bounds of the squashed Gaussian's log standard deviation (SB3 and the SAC authors' code)."""


class ActorQ(nn.Module):
    """Actor and ``n_critics`` Q heads on one image encoder, and their targets.

    Args:
        encoder: image encoder exposing ``features_dim``.
        action_dim: action dimensions (the actor acts in [-1, 1]).
        head_hidden: hidden width of the MLP heads (``None``: single linear layers).
        n_critics: 2 for SAC/TD3 (clipped double Q), 1 for DDPG.
        stochastic: a tanh-squashed Gaussian actor (SAC) instead of a deterministic tanh actor (TD3/DDPG).
        init_sigma: the stochastic actor's initial standard deviation (before the tanh), as for the on-policy
            Gaussian (``models.init_sigma``): a wide start ends VISTA episodes at the steering-wheel limit.
        act: hidden activation of the heads.
        precision: ``fp32``, or ``bf16`` (the encoders run under bfloat16 autocast, the heads in float32).
    """

    def __init__(self, encoder: nn.Module, action_dim: int, head_hidden: int | None, n_critics: int, stochastic: bool,
                 init_sigma: float = 1.0, act: type[nn.Module] = nn.ReLU, precision: str = "fp32") -> None:
        super().__init__()
        if precision not in PRECISIONS:
            raise ValueError(f"precision {precision!r} is not allowed; choose {' or '.join(PRECISIONS)}")
        self.encoder, self.precision, self.stochastic = encoder, precision, stochastic
        self.features_dim, self.action_dim = int(encoder.features_dim), action_dim
        def head(in_dim: int, out_dim: int, gain: float) -> nn.Sequential:  # None: linear (the authors' networks)
            return linear(in_dim, out_dim) if head_hidden is None else mlp(in_dim, head_hidden, out_dim, gain, act=act)

        self.actor = head(self.features_dim, (2 if stochastic else 1) * action_dim, 0.01)
        if stochastic:
            with torch.no_grad():
                self.actor[-1].bias[action_dim:] = math.log(init_sigma)
        self.critics = nn.ModuleList(head(self.features_dim + action_dim, 1, 1.0) for _ in range(n_critics))
        self.target_encoder = copy.deepcopy(encoder)
        self.target_critics = copy.deepcopy(self.critics)
        self.target_actor = None if stochastic else copy.deepcopy(self.actor)
        for module in self.targets():
            module.requires_grad_(False)

    def targets(self) -> list[nn.Module]:
        """The target networks."""
        return [m for m in (self.target_encoder, self.target_critics, self.target_actor) if m is not None]

    def online(self) -> list[nn.Module]:
        """The networks the targets follow, in the order of :meth:`targets`."""
        return [self.encoder, self.critics] + ([] if self.stochastic else [self.actor])

    def critic_parameters(self) -> list[nn.Parameter]:
        """What the critic loss trains: the encoder and the Q heads."""
        return [*self.encoder.parameters(), *self.critics.parameters()]

    def features(self, obs: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Encoder (or target-encoder) features of a batch of HWC images, in float32."""
        encoder = self.target_encoder if target else self.encoder
        if self.precision == "fp32":
            return encoder(obs)
        with torch.autocast(device_type=obs.device.type, dtype=torch.bfloat16):
            features = encoder(obs)
        return features.float()

    def q_values(self, features: torch.Tensor, actions: torch.Tensor, target: bool = False) -> torch.Tensor:
        """``(n_critics, B)`` Q-values of ``actions``."""
        critics = self.target_critics if target else self.critics
        x = torch.cat([features, actions], dim=-1)
        return torch.stack([q(x).squeeze(-1) for q in critics])

    def deterministic(self, features: torch.Tensor, target: bool = False) -> torch.Tensor:
        """The actor's action without exploration: ``tanh`` of the Gaussian's mean (SAC) or of the actor's output."""
        actor = self.target_actor if target and self.target_actor is not None else self.actor
        out = actor(features)
        return torch.tanh(out[..., :self.action_dim] if self.stochastic else out)

    def sample(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """A reparameterized squashed-Gaussian action and its log-density (with the tanh correction), SAC only."""
        mu, log_std = self.actor(features).chunk(2, dim=-1)
        log_std = log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)
        u = mu + log_std.exp() * torch.randn_like(mu)
        action = torch.tanh(u)
        gauss = -0.5 * ((u - mu) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)
        # log(1 - tanh(u)^2) written stably: 2 * (log 2 - u - softplus(-2u)).
        correction = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
        return action, (gauss - correction).sum(-1)

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The evaluation action (Algorithm 1 line 17) for a batch of observations."""
        return self.deterministic(self.features(obs))

    @torch.no_grad()
    def soft_update(self, tau: float) -> None:
        """``target <- (1 - tau) * target + tau * online`` for every target network (buffers copied)."""
        for target, online in zip(self.targets(), self.online(), strict=True):
            t_params, o_params = list(target.parameters()), list(online.parameters())
            torch._foreach_lerp_(t_params, o_params, tau)
            for t_buf, o_buf in zip(target.buffers(), online.buffers(), strict=True):
                t_buf.copy_(o_buf)


def create_actor_q(name: str, obs_space: object, action_space: object, cfg: object, n_critics: int,
                   stochastic: bool) -> ActorQ:
    """:class:`ActorQ` with the encoder and head width of the registered network ``name`` (see
    :func:`avlib.models.create_policy`)."""
    from avlib.models.layers import image_shape

    if name not in NETWORKS:
        raise ValueError(f"unknown model {name!r}; choose one of {', '.join(NETWORKS)}")
    action_dim = check_action_space(name, action_space)
    encoder, hidden, act = NETWORKS[name].build(*image_shape(obs_space, name), cfg)
    return ActorQ(encoder, action_dim, hidden, n_critics, stochastic, init_sigma=cfg.init_sigma, act=act,
                  precision=cfg.precision)
