"""AC-ViT's encoder: a ViT after Dosovitskiy et al. 2020 (patch embedding, class token, pre-norm blocks).

The paper feeds 144x144 RGB images cut into 16x16 patches; any size divisible by the patch works, which
lets the tests run a tiny one.
"""

from __future__ import annotations

import torch
from torch import nn

from avlib.models.config import ViTConfig
from avlib.models.layers import ObservationSizeError, to_nchw


class ViTEncoder(nn.Module):
    """Patchify -> add class token and learned positions -> transformer blocks -> LayerNorm of the class token."""

    def __init__(self, height: int, width: int, channels: int, cfg: ViTConfig) -> None:
        super().__init__()
        p = cfg.patch_size
        if height % p or width % p:
            raise ObservationSizeError(f"vit: observation {height}x{width} is not divisible by the patch size {p}; "
                                       f"use e.g. 144x144 (the paper's size)")
        num_patches = (height // p) * (width // p)
        self.patch_embed = nn.Conv2d(channels, cfg.embed_dim, kernel_size=p, stride=p)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, cfg.embed_dim))
        self.pos_embed = nn.Parameter(torch.randn(1, num_patches + 1, cfg.embed_dim) * 0.02)
        block = nn.TransformerEncoderLayer(cfg.embed_dim, cfg.num_heads, int(cfg.embed_dim * cfg.mlp_ratio),
                                           dropout=0.0, activation="gelu", batch_first=True, norm_first=True)
        self.blocks = nn.TransformerEncoder(block, cfg.depth, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(cfg.embed_dim)
        self.features_dim = cfg.embed_dim

    def forward_features(self, obs: torch.Tensor) -> torch.Tensor:
        """All tokens after the blocks, ``(N, 1 + patches, embed_dim)``."""
        x = self.patch_embed(to_nchw(obs)).flatten(2).transpose(1, 2)
        x = torch.cat([self.cls_token.expand(x.shape[0], -1, -1), x], dim=1) + self.pos_embed
        return self.norm(self.blocks(x))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The class token's features, which the actor and critic MLPs read."""
        return self.forward_features(obs)[:, 0]
