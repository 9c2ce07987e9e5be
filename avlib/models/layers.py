"""Pieces shared by every policy: input checks, image normalization and MLP heads."""

from __future__ import annotations

import torch
from torch import nn


class ObservationSizeError(ValueError):
    """The observation size does not fit the network; the message names the size and what is allowed."""


def image_shape(obs_space: object, model: str) -> tuple[int, int, int]:
    """``(height, width, channels)`` of an HWC image observation space, or a clear error."""
    shape = getattr(obs_space, "shape", None)
    if shape is None or len(shape) != 3 or shape[2] not in (1, 3, 4):
        raise ObservationSizeError(f"{model}: needs an HWC image observation space (H, W, 1|3|4), got shape {shape}")
    return int(shape[0]), int(shape[1]), int(shape[2])


def to_nchw(obs: torch.Tensor) -> torch.Tensor:
    """A batch of HWC images (uint8 0..255 or float on the same scale) as float NCHW in [0, 1].

    Rollout memory stays uint8; scaling here means every algorithm and Stable-Baselines3 see the same network.
    The permuted view is channels-last in memory, the layout oneDNN convolutions run fastest on.
    """
    if obs.ndim != 4:
        raise ObservationSizeError(f"expected a batch of HWC images (N, H, W, C), got a tensor of shape {tuple(obs.shape)}")
    x = obs.permute(0, 3, 1, 2)
    # In place only on the fresh float copy of uint8 input: a float input may share memory with the caller's array.
    return x.float().div_(255.0) if x.dtype == torch.uint8 else x.div(255.0)


def mlp(in_dim: int, hidden: int, out_dim: int, out_gain: float, act: type[nn.Module] = nn.ReLU) -> nn.Sequential:
    """``Linear -> act -> Linear`` with orthogonal weights; ``out_gain`` scales the output layer."""
    first, last = nn.Linear(in_dim, hidden), nn.Linear(hidden, out_dim)
    nn.init.orthogonal_(first.weight, gain=2**0.5)
    nn.init.zeros_(first.bias)
    nn.init.orthogonal_(last.weight, gain=out_gain)
    nn.init.zeros_(last.bias)
    return nn.Sequential(first, act(), last)


def linear(in_dim: int, out_dim: int) -> nn.Sequential:
    """One ``Linear`` layer with PyTorch's default initialization (the authors' heads), in a ``Sequential`` as
    :func:`mlp` returns, so the output layer is ``[-1]`` either way."""
    return nn.Sequential(nn.Linear(in_dim, out_dim))
