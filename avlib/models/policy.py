"""One policy interface for every algorithm: an image encoder plus actor and critic MLP heads."""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

from avlib.models.config import PRECISIONS, SharedModelSettings
from avlib.models.layers import linear, mlp


class SoftplusHead:
    """avlib's Gaussian transforms: ``mu`` as the actor gives it, ``sigma = softplus(b) + min_sigma``, starting at
    ``init_sigma`` (both in units of the action half-range)."""

    def __init__(self, init_sigma: float, min_sigma: float) -> None:
        self.min_sigma = min_sigma
        self.sigma_bias = _softplus_inverse(init_sigma - min_sigma)
        """The raw sigma output's initial bias (the actor's other outputs start near 0)."""

    def __call__(self, raw_mu: torch.Tensor, raw_sigma: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return raw_mu, F.softplus(raw_sigma) + self.min_sigma


class BoundedHead:
    """The authors' transforms: ``mu = mu_max tanh(a)``, ``sigma = sigma_scale sigmoid(b) + sigma_floor``, given in
    units of the action half-range (see :func:`gaussian_head`)."""

    sigma_bias = 0.0

    def __init__(self, mu_max: float, sigma_scale: float, sigma_floor: float) -> None:
        self.mu_max, self.sigma_scale, self.sigma_floor = mu_max, sigma_scale, sigma_floor

    def __call__(self, raw_mu: torch.Tensor, raw_sigma: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.mu_max * torch.tanh(raw_mu), self.sigma_scale * torch.sigmoid(raw_sigma) + self.sigma_floor


def gaussian_head(cfg: SharedModelSettings, action_space: object, algo: str | None = None) -> SoftplusHead | BoundedHead:
    """The head ``cfg.head`` picks. ``authors`` takes its values in the action's units (VISTA: 1/m) and divides them
    by the half-range of ``action_space`` (a bounded Box symmetric about 0), the unit of the policy's actions;
    REINFORCE (``algo``) uses ``sigma_scale_reinforce``."""
    if cfg.head == "softplus":
        return SoftplusHead(cfg.init_sigma, cfg.min_sigma)
    import numpy as np

    low, high = np.asarray(getattr(action_space, "low", np.nan)), np.asarray(getattr(action_space, "high", np.nan))
    half = (high - low) / 2.0
    if not (np.all(np.isfinite(half)) and np.all(half > 0) and np.allclose(low, -high)):
        raise ValueError(f"models.head: authors needs a bounded action Box symmetric about 0, got {action_space}; "
                         "use head: softplus")
    a = cfg.authors_head
    scale = a.sigma_scale_reinforce if algo == "reinforce" else a.sigma_scale
    unit = torch.as_tensor(half, dtype=torch.float32)
    return BoundedHead(a.max_curvature / unit, scale / unit, a.sigma_floor / unit)


class ActorCritic(nn.Module):
    """Gaussian actor and value critic on a shared image encoder.

    ``forward(obs)`` returns ``(mu, sigma, value)``: the Gaussian over the (normalized, [-1, 1]) action the
    paper samples steering commands from, and the critic's state value. REINFORCE ignores the value. The actor and
    critic are MLPs of width ``head_hidden``, or single linear layers where it is ``None``. ``head``
    (:func:`gaussian_head`) turns the actor's two raw outputs per action dimension into ``(mu, sigma)``.
    """

    def __init__(self, encoder: nn.Module, action_dim: int, head_hidden: int | None, head: SoftplusHead | BoundedHead,
                 act: type[nn.Module] = nn.ReLU, precision: str = "fp32") -> None:
        super().__init__()
        if precision not in PRECISIONS:
            raise ValueError(f"precision {precision!r} is not allowed; choose {' or '.join(PRECISIONS)}")
        self.encoder = encoder
        self.precision = precision
        self.features_dim = int(encoder.features_dim)
        self.action_dim = action_dim
        self.head = head
        if head_hidden is None:  # linear heads on the encoder's features (the authors' networks)
            self.actor, self.critic = linear(self.features_dim, 2 * action_dim), linear(self.features_dim, 1)
        else:  # small output gain: the initial policy is centred with the same spread in every state
            self.actor = mlp(self.features_dim, head_hidden, 2 * action_dim, out_gain=0.01, act=act)
            self.critic = mlp(self.features_dim, head_hidden, 1, out_gain=1.0, act=act)
        with torch.no_grad():
            self.actor[-1].bias[action_dim:] = head.sigma_bias

    def forward_head(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(mu, sigma, value)`` from encoder features."""
        mu, sigma = self.head(*self.actor(features).chunk(2, dim=-1))
        return mu, sigma, self.critic(features).squeeze(-1)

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
