"""One policy interface for every algorithm: an image encoder plus actor and critic MLP heads."""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from avlib.models.config import PRECISIONS
from avlib.models.layers import mlp


class ActorCritic(nn.Module):
    """Gaussian actor and value critic on a shared image encoder.

    ``forward(obs)`` returns ``(mu, sigma, value)``: the Gaussian over the (normalized, [-1, 1]) action the
    paper samples steering commands from, and the critic's state value. REINFORCE ignores the value.
    """

    def __init__(self, encoder: nn.Module, action_dim: int, head_hidden: int, init_sigma: float, min_sigma: float,
                 act: type[nn.Module] = nn.ReLU, precision: str = "fp32") -> None:
        super().__init__()
        if precision not in PRECISIONS:
            raise ValueError(f"precision {precision!r} is not allowed; choose {' or '.join(PRECISIONS)}")
        self.encoder = encoder
        self.precision = precision
        self.features_dim = int(encoder.features_dim)
        self.action_dim = action_dim
        self.min_sigma = min_sigma
        # Small output gain: the initial policy is centred with the same spread in every state.
        self.actor = mlp(self.features_dim, head_hidden, 2 * action_dim, out_gain=0.01, act=act)
        self.critic = mlp(self.features_dim, head_hidden, 1, out_gain=1.0, act=act)
        with torch.no_grad():
            self.actor[-1].bias[action_dim:] = _softplus_inverse(init_sigma - min_sigma)

    def forward_head(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(mu, sigma, value)`` from encoder features."""
        mu, raw_sigma = self.actor(features).chunk(2, dim=-1)
        return mu, F.softplus(raw_sigma) + self.min_sigma, self.critic(features).squeeze(-1)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(mu, sigma, value)`` for a batch of HWC images.

        With ``precision="bf16"`` only the encoder runs under bfloat16 autocast; its features return to float32
        before the heads, so the Gaussian, its log-probabilities and the value keep full precision.
        """
        if self.precision == "fp32":
            return self.forward_head(self.encoder(obs))
        with torch.autocast(device_type=obs.device.type, dtype=torch.bfloat16):
            features = self.encoder(obs)
        return self.forward_head(features.float())

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        """The evaluation action (Algorithm 1 line 17): the Gaussian's mean."""
        return self.forward(obs)[0]


def _softplus_inverse(y: float) -> float:
    return y + math.log(-math.expm1(-y))


def log_prob_entropy(mu: torch.Tensor, sigma: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Log-density of ``actions`` under N(mu, sigma^2) and the entropy, both summed over action dimensions.

    Written out instead of ``torch.distributions.Normal`` to skip its argument validation on the hot path.
    """
    log_sigma = sigma.log()
    logp = -0.5 * ((actions - mu) / sigma) ** 2 - log_sigma - 0.5 * math.log(2 * math.pi)
    entropy = 0.5 + 0.5 * math.log(2 * math.pi) + log_sigma
    return logp.sum(-1), entropy.sum(-1)
