"""torchvision's ResNet50, randomly initialised (no weights can be downloaded), as an encoder."""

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
        net = resnet50(weights=None)
        if channels != 3:
            net.conv1 = nn.Conv2d(channels, 64, kernel_size=7, stride=2, padding=3, bias=False)
        self.features_dim = net.fc.in_features
        net.fc = nn.Identity()
        self.net = net

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Features of a batch of HWC images."""
        return self.net(to_nchw(obs))
