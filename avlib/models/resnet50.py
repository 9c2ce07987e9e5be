"""torchvision's ResNet50, randomly initialised (no weights can be downloaded), as an encoder.

By default built with GroupNorm instead of BatchNorm (``models.resnet50.norm``): acting runs at batch size 1 and
PPO/A2C minibatches are small and highly correlated, where batch statistics are noisy or degenerate.
"""

from __future__ import annotations

import torch
from torch import nn

from avlib.models.config import ResNetConfig
from avlib.models.layers import ObservationSizeError, to_nchw

MIN_SIZE = 32
"""Below 32 pixels the five stride-2 stages leave less than one pixel."""


class ResNet50Encoder(nn.Module):
    """ResNet50 up to global average pooling: 2048 features (the classifier is dropped)."""

    def __init__(self, height: int, width: int, channels: int, cfg: ResNetConfig) -> None:
        super().__init__()
        from torchvision.models import resnet50

        if min(height, width) < MIN_SIZE:
            raise ObservationSizeError(f"resnet50: observation {height}x{width} is too small; needs at least "
                                       f"{MIN_SIZE}x{MIN_SIZE} pixels (paper: 128x128)")
        # GroupNorm(32) divides every ResNet50 width (64 ... 2048); zero-init residual branches start each block
        # as the identity, which keeps a randomly initialised 50-layer stack tame without batch statistics.
        norm = {"norm_layer": lambda c: nn.GroupNorm(32, c), "zero_init_residual": True} if cfg.norm == "group" else {}
        net = resnet50(weights=None, **norm)
        if channels != 3:
            net.conv1 = nn.Conv2d(channels, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.features_dim = net.fc.in_features
        net.fc = nn.Identity()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Features of a batch of HWC images."""
        return self.net(to_nchw(obs))
