"""Network hyperparameters (``params.yaml: models``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, get_args

from avlib.schema import ParamsError, bounded


@dataclass
class CNNConfig:
    """The 5-layer GroupNorm CNN of Wang et al. 2022 (strided, PilotNet-style)."""

    head_hidden: int = bounded(100, 1, 65536, doc="hidden width of the actor and critic heads")
    gn_groups: int = bounded(2, 1, 24, doc="GroupNorm groups; must divide 24, 36, 48 and 64")

    def __post_init__(self) -> None:
        bad = [c for c in (24, 36, 48, 64) if c % self.gn_groups]
        if bad:
            raise ParamsError(f"gn_groups: {self.gn_groups} does not divide the channel counts {bad}; use 1, 2, 3, 4, 6 or 12")


@dataclass
class ViTConfig:
    """AC-ViT: a ViT on 144x144 images with actor and critic MLP heads (paper Figure 1)."""

    patch_size: int = bounded(16, 1, 144, doc="square patch size in pixels")
    embed_dim: int = bounded(192, 8, 4096, doc="token width")
    depth: int = bounded(6, 1, 48, doc="number of transformer blocks")
    num_heads: int = bounded(3, 1, 64, doc="attention heads per block")
    mlp_ratio: float = bounded(4.0, 0.25, 16.0, doc="hidden width of each block's MLP, as a multiple of embed_dim")
    head_hidden: int = bounded(2048, 1, 65536, doc="hidden width of the actor and critic MLPs")

    def __post_init__(self) -> None:
        if self.embed_dim % self.num_heads:
            raise ParamsError(f"embed_dim: {self.embed_dim} is not divisible by num_heads {self.num_heads}")


@dataclass
class CNNAuthorsConfig:
    """The authors' CNN (``cnn_authors``): five 3x3 stride-1 padded GroupNorm convolutions (24-36-48-64-2 channels,
    8-9-12-64-1 groups), then two fully connected layers and linear heads (DRIVE-Sim fdcac1e
    ``vista_nautilus/ppo/minimal_ppo_continuous.py``, ``vista_nautilus/models/a2c_cnn.py``)."""

    fc_hidden: int = bounded(100, 1, 65536, doc="width of the two fully connected layers (authors: 100)")


@dataclass
class ViTAuthorsConfig:
    """The authors' AC-ViT (``vit_authors``, DRIVE-Sim 19f694e ``vista_nautilus/models/simple_vit_ac.py`` as the PPO
    and A2C scripts build it): on the 144x144 resized crop, patch 16 (81 tokens), 1024 wide, 6 blocks, 16 heads of 64,
    MLP 2048, linear heads."""

    patch_size: int = bounded(16, 1, 144, doc="square patch size in pixels (authors: 16)")
    dim: int = bounded(1024, 4, 8192, doc="token width, a multiple of 4 (authors: 1024)")
    depth: int = bounded(6, 1, 48, doc="transformer blocks (authors: 6)")
    heads: int = bounded(16, 1, 64, doc="attention heads per block (authors: 16)")
    dim_head: int = bounded(64, 1, 1024, doc="width of each head (authors: 64)")
    mlp_dim: int = bounded(2048, 1, 65536, doc="hidden width of each block's MLP (authors: 2048)")

    def __post_init__(self) -> None:
        if self.dim % 4:
            raise ParamsError(f"dim: {self.dim} is not a multiple of 4 (the sine-cosine positions need four quarters)")


@dataclass
class ResNetConfig:
    """torchvision's ResNet50, randomly initialised, with the same heads."""

    head_hidden: int = bounded(256, 1, 65536, doc="hidden width of the actor and critic heads")
    norm: Literal["group", "batch"] = "group"
    """``group``: torchvision's ResNet50 built with GroupNorm(32) (batch-size independent: RL acts at batch 1 and
    learns on small minibatches); ``batch``: its stock BatchNorm (running statistics while acting)."""


@dataclass
class AuthorsHead:
    """The Gaussian head of the authors' scripts (``models.head: authors``), in the action's own units (VISTA: 1/m).

    ``mu = max_curvature * tanh(a)``, ``sigma = sigma_scale * sigmoid(b) + sigma_floor`` on the actor's two raw
    outputs (DRIVE-Sim 19f694e ``vista_nautilus/models/a2c_cnn.py``, ``models/simple_vit_ac.py`` and
    ``ppo/minimal_ppo_continuous.py``: 1/8, 0.1, 0.005; REINFORCE ``REINFORCE/collision_reinforce.py`` with
    ``helper.run_driving_model``: ``max_std`` 0.01). An untrained actor (raw outputs near 0) starts at sigma
    ``sigma_scale / 2 + sigma_floor``: 0.055 1/m (REINFORCE 0.010). The policy divides both by the action box's
    half-range (``ActionScaler`` maps [-1, 1] onto the box), so the environment receives these values in 1/m.
    """

    max_curvature: float = bounded(0.125, 0.0, 100.0, lo_open=True, doc="bound of mu, action units (authors: 1/8 1/m)")
    sigma_scale: float = bounded(0.1, 0.0, 100.0, doc="range of the sigmoid part of sigma (authors: 0.1 for PPO, A2C "
                                 "and the ViT)")
    sigma_scale_reinforce: float = bounded(0.01, 0.0, 100.0, doc="sigma_scale of REINFORCE (authors: 0.01)")
    sigma_floor: float = bounded(0.005, 0.0, 100.0, lo_open=True, doc="lowest sigma, action units (authors: 0.005)")


Precision = Literal["fp32", "bf16"]
PRECISIONS: tuple[str, ...] = get_args(Precision)
"""The compute precisions a policy can run at (see :attr:`SharedModelSettings.precision`)."""


@dataclass
class SharedModelSettings:
    """What every network shares: the Gaussian head, gradient clipping and the compute precision. The schema of
    ``params.yaml: models`` (:class:`avlib.models.ModelsConfig`) adds one settings section per registered network."""

    init_sigma: float = bounded(0.03, 1e-3, 10.0, doc="initial standard deviation of the action Gaussian, in units of "
                                "the action range's half-width (VISTA, curvature box +-0.3354 1/m: 0.03 -> 0.010 1/m, "
                                "well inside the 0.0559 1/m where the 130-degree steering-wheel limit ends an episode)")
    min_sigma: float = bounded(1e-3, 1e-6, 1.0, doc="lower bound on the Gaussian's standard deviation")
    head: Literal["softplus", "authors"] = "softplus"
    """The on-policy Gaussian's output transforms: ``softplus`` = mu unbounded, ``sigma = softplus(b) + min_sigma``
    starting at ``init_sigma`` (units of the action half-range); ``authors`` = the authors' bounded head
    (:class:`AuthorsHead`; ``init_sigma`` and ``min_sigma`` unused)."""
    authors_head: AuthorsHead = field(default_factory=AuthorsHead)
    """Settings of ``head: authors``."""
    clip_grad: list[str] = field(default_factory=lambda: ["vit"])
    """Networks whose updates clip the gradient norm at the algorithm's ``max_grad_norm``. The paper clips at 2.0
    for the AC-ViT only (``[vit]``); ``[cnn, vit, resnet50]`` clips every network (the norm is still reported)."""
    precision: Precision = "fp32"
    """``fp32``: everything in float32 (the paper's setting, and bit-for-bit reproducible on one machine);
    ``bf16``: the image encoder runs under bfloat16 autocast (weights, optimizer, heads, log-probabilities and
    losses stay float32) — about 1.6x faster PPO-CNN updates on CPUs with AMX/AVX-512-BF16 and on recent GPUs,
    slower on CPUs without bfloat16 units."""
