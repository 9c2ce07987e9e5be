"""The authors' CNN (DRIVE-Sim fdcac1e ``vista_nautilus/ppo/minimal_ppo_continuous.py`` and
``vista_nautilus/models/a2c_cnn.py``): five padded 3x3 convolutions at stride 1, no pooling, so the fully connected
layer sees every pixel of the 70x310 crop (about 4.4 M parameters, ~2.3 GFLOPs a forward pass)."""

from __future__ import annotations

import torch
from torch import nn

from avlib.models.config import CNNAuthorsConfig
from avlib.models.layers import to_nchw

LAYERS = ((24, 8), (36, 9), (48, 12), (64, 64), (2, 1))
"""(out channels, GroupNorm groups) of the five 3x3 stride-1 padding-1 convolutions."""


class CNNAuthorsEncoder(nn.Module):
    """(Conv 3x3 -> GroupNorm -> ReLU) x 5, flattened (2 x H x W), then Linear -> ReLU -> Linear -> ReLU; the actor
    and critic are single linear layers on its ``features_dim`` outputs."""

    def __init__(self, height: int, width: int, channels: int, cfg: CNNAuthorsConfig) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        in_ch = channels
        for out_ch, groups in LAYERS:
            layers += [nn.Conv2d(in_ch, out_ch, 3, stride=1, padding=1), nn.GroupNorm(groups, out_ch),
                       nn.ReLU(inplace=True)]
            in_ch = out_ch
        hidden = cfg.fc_hidden
        self.net = nn.Sequential(*layers, nn.Flatten(), nn.Linear(in_ch * height * width, hidden), nn.ReLU(),
                                 nn.Linear(hidden, hidden), nn.ReLU())
        self.features_dim = hidden

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Features of a batch of HWC images."""
        return self.net(to_nchw(obs))
