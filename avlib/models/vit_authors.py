"""The authors' AC-ViT (DRIVE-Sim fbfc42c/19f694e ``vista_nautilus/models/simple_vit_ac.py``, the "SimpleViT" shape of
Beyer et al. 2022): patch tokens embedded by LayerNorm -> Linear -> LayerNorm, fixed 2-D sine-cosine positions, no
class token, pre-LayerNorm blocks, a final LayerNorm and the mean over tokens; linear actor and critic heads read it.

The authors feed it the 70x310 crop resized to 144x144 (observation ``crop_resized``); any size divisible by the
patch works, which lets the tests run a tiny one.
"""

from __future__ import annotations

import torch
from torch import nn

from avlib.models.config import ViTAuthorsConfig
from avlib.models.layers import ObservationSizeError, to_nchw


def sincos_positions(rows: int, cols: int, dim: int, temperature: float = 10000.0) -> torch.Tensor:
    """``(rows * cols, dim)`` fixed position codes of a token grid (row-major): a quarter of the channels each
    ``sin(x w)``, ``cos(x w)``, ``sin(y w)``, ``cos(y w)`` with ``w_k = temperature ** (-k / (dim / 4 - 1))``."""
    if dim % 4:
        raise ValueError(f"vit_authors: dim {dim} must be a multiple of 4 for the sine-cosine positions")
    quarter = dim // 4
    freq = temperature ** -(torch.arange(quarter, dtype=torch.float32) / max(quarter - 1, 1))
    y, x = torch.meshgrid(torch.arange(rows, dtype=torch.float32), torch.arange(cols, dtype=torch.float32),
                          indexing="ij")
    xw, yw = x.reshape(-1, 1) * freq, y.reshape(-1, 1) * freq
    return torch.cat([xw.sin(), xw.cos(), yw.sin(), yw.cos()], dim=1)


class Attention(nn.Module):
    """Pre-LayerNorm multi-head self-attention with bias-free projections."""

    def __init__(self, dim: int, heads: int, dim_head: int) -> None:
        super().__init__()
        self.heads, self.dim_head = heads, dim_head
        self.norm = nn.LayerNorm(dim)
        self.qkv = nn.Linear(dim, 3 * heads * dim_head, bias=False)
        self.out = nn.Linear(heads * dim_head, dim, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The attention output (the block adds the residual)."""
        n, t, _ = x.shape
        q, k, v = self.qkv(self.norm(x)).view(n, t, 3, self.heads, self.dim_head).permute(2, 0, 3, 1, 4)
        mixed = nn.functional.scaled_dot_product_attention(q, k, v)
        return self.out(mixed.transpose(1, 2).reshape(n, t, self.heads * self.dim_head))


class Block(nn.Module):
    """``x + attention(x)``, then ``x + MLP(x)`` (LayerNorm -> Linear -> GELU -> Linear)."""

    def __init__(self, dim: int, heads: int, dim_head: int, mlp_dim: int) -> None:
        super().__init__()
        self.attention = Attention(dim, heads, dim_head)
        self.mlp = nn.Sequential(nn.LayerNorm(dim), nn.Linear(dim, mlp_dim), nn.GELU(), nn.Linear(mlp_dim, dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """The block's output tokens."""
        x = x + self.attention(x)
        return x + self.mlp(x)


class ViTAuthorsEncoder(nn.Module):
    """Patchify -> embed -> add positions -> blocks -> LayerNorm -> mean over tokens (``features_dim = dim``)."""

    def __init__(self, height: int, width: int, channels: int, cfg: ViTAuthorsConfig) -> None:
        super().__init__()
        p = cfg.patch_size
        if height % p or width % p:
            raise ObservationSizeError(f"vit_authors: observation {height}x{width} is not divisible by the patch size "
                                       f"{p}; use 144x144 (the authors' resized crop, observation crop_resized)")
        self.patch = p
        patch_dim = channels * p * p
        self.embed = nn.Sequential(nn.LayerNorm(patch_dim), nn.Linear(patch_dim, cfg.dim), nn.LayerNorm(cfg.dim))
        self.register_buffer("positions", sincos_positions(height // p, width // p, cfg.dim), persistent=False)
        self.blocks = nn.Sequential(*[Block(cfg.dim, cfg.heads, cfg.dim_head, cfg.mlp_dim) for _ in range(cfg.depth)])
        self.norm = nn.LayerNorm(cfg.dim)
        self.features_dim = cfg.dim

    def patches(self, obs: torch.Tensor) -> torch.Tensor:
        """``(N, tokens, p * p * C)`` row-major patches of a batch of HWC images, each flattened (row, column,
        channel)."""
        x = to_nchw(obs)
        n, c, h, w = x.shape
        p = self.patch
        x = x.reshape(n, c, h // p, p, w // p, p).permute(0, 2, 4, 3, 5, 1)
        return x.reshape(n, (h // p) * (w // p), p * p * c)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """The mean of the final tokens."""
        x = self.embed(self.patches(obs)) + self.positions
        return self.norm(self.blocks(x)).mean(dim=1)
