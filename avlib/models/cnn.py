"""The 5-layer GroupNorm CNN of Wang et al. 2022 (PilotNet-style), the paper's CNN for every algorithm."""

from __future__ import annotations

import torch
from torch import nn

from avlib.models.config import CNNConfig
from avlib.models.layers import ObservationSizeError, to_nchw

# (out channels, kernel, stride): 24, 36, 48 channels 5x5 stride 2, then 64, 64 channels 3x3 stride 1.
LAYERS = ((24, 5, 2), (36, 5, 2), (48, 5, 2), (64, 3, 1), (64, 3, 1))


def _out_size(n: int) -> int:
    for _, k, s in LAYERS:
        n = (n - k) // s + 1
    return n


MIN_SIZE = next(n for n in range(1, 1000) if _out_size(n) >= 1)
"""Smallest height/width the unpadded stack maps to at least one pixel (61)."""


class CNNEncoder(nn.Module):
    """Conv -> GroupNorm -> ReLU five times, flattened; ``features_dim`` comes from a dummy forward pass."""

    def __init__(self, height: int, width: int, channels: int, cfg: CNNConfig) -> None:
        super().__init__()
        if min(height, width) < MIN_SIZE:
            raise ObservationSizeError(f"cnn: observation {height}x{width} is too small; the 5-layer CNN needs at "
                                       f"least {MIN_SIZE}x{MIN_SIZE} pixels (paper: 70x310)")
        layers: list[nn.Module] = []
        in_ch = channels
        for out_ch, k, s in LAYERS:
            # In place: GroupNorm's backward needs its input, not its output, so ReLU may overwrite the latter.
            layers += [nn.Conv2d(in_ch, out_ch, k, stride=s), nn.GroupNorm(cfg.gn_groups, out_ch), nn.ReLU(inplace=True)]
            in_ch = out_ch
        self.net = nn.Sequential(*layers, nn.Flatten())
        with torch.no_grad():
            self.features_dim = int(self.net(torch.zeros(1, channels, height, width)).shape[1])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Features of a batch of HWC images."""
        return self.net(to_nchw(obs))
