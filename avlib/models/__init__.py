"""Policies by name: ``create_policy("cnn" | "vit" | "resnet50" | "cnn_authors" | "vit_authors", obs_space,
action_space, cfg)``.

Every policy is an :class:`~avlib.models.policy.ActorCritic`: an encoder exposing ``features_dim`` and
actor/critic MLP heads, returning ``(mu, sigma, value)`` for a batch of uint8 HWC images.

Example:
    >>> import gymnasium, numpy as np
    >>> from avlib.models import create_policy
    >>> from avlib.models import ModelsConfig
    >>> obs = gymnasium.spaces.Box(0, 255, (70, 310, 3), np.uint8)
    >>> act = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
    >>> create_policy("cnn", obs, act, ModelsConfig()).features_dim
    4096
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, make_dataclass
from typing import TYPE_CHECKING

from avlib.models.config import (
    CNNAuthorsConfig,
    CNNConfig,
    ResNetConfig,
    SharedModelSettings,
    ViTAuthorsConfig,
    ViTConfig,
)

if TYPE_CHECKING:
    from torch import nn

    from avlib.models.policy import ActorCritic


def _cnn(h: int, w: int, c: int, cfg: ModelsConfig) -> tuple[nn.Module, int, type]:
    from torch import nn

    from avlib.models.cnn import CNNEncoder

    return CNNEncoder(h, w, c, cfg.cnn), cfg.cnn.head_hidden, nn.ReLU


def _vit(h: int, w: int, c: int, cfg: ModelsConfig) -> tuple[nn.Module, int, type]:
    from torch import nn

    from avlib.models.vit import ViTEncoder

    return ViTEncoder(h, w, c, cfg.vit), cfg.vit.head_hidden, nn.GELU


def _resnet50(h: int, w: int, c: int, cfg: ModelsConfig) -> tuple[nn.Module, int, type]:
    from torch import nn

    from avlib.models.resnet50 import ResNet50Encoder

    return ResNet50Encoder(h, w, c, cfg.resnet50), cfg.resnet50.head_hidden, nn.ReLU


def _cnn_authors(h: int, w: int, c: int, cfg: ModelsConfig) -> tuple[nn.Module, None, type]:
    from torch import nn

    from avlib.models.cnn_authors import CNNAuthorsEncoder

    return CNNAuthorsEncoder(h, w, c, cfg.cnn_authors), None, nn.ReLU


def _vit_authors(h: int, w: int, c: int, cfg: ModelsConfig) -> tuple[nn.Module, None, type]:
    from torch import nn

    from avlib.models.vit_authors import ViTAuthorsEncoder

    return ViTAuthorsEncoder(h, w, c, cfg.vit_authors), None, nn.GELU


@dataclass(frozen=True)
class NetworkEntry:
    """One registered network."""

    build: Callable[[int, int, int, ModelsConfig], tuple]
    """``(height, width, channels, params.models)`` -> (encoder, head width or ``None`` for linear heads, head
    activation class)."""
    settings: type
    """The dataclass of its ``params.yaml: models.<name>`` section."""
    title: str
    """Its name in tables and figures."""
    observation: str = "cnn"
    """The observation kind a trace-driven task renders for it (:data:`avlib.envs.vista.regions.OBSERVATIONS`)."""
    paper_network: str | None = None
    """The paper's network it stands for, by the paper's name (``CNN``, ``AC-ViT``, ``ResNet50``): the key of its
    rows in the paper's Table 1 and claims (:mod:`avlib.analysis.published`); ``None`` for a network the paper
    did not use."""
    origin: str = "avlib"
    """Whose design it is: ``avlib`` (avlib's reading of the paper's text) or ``authors`` (the authors' scripts)."""


NETWORKS = {"cnn": NetworkEntry(_cnn, CNNConfig, "CNN", paper_network="CNN"),
            "vit": NetworkEntry(_vit, ViTConfig, "AC-ViT", observation="vit", paper_network="AC-ViT"),
            "resnet50": NetworkEntry(_resnet50, ResNetConfig, "ResNet50", paper_network="ResNet50"),
            "cnn_authors": NetworkEntry(_cnn_authors, CNNAuthorsConfig, "CNN (authors')", paper_network="CNN",
                                        origin="authors"),
            "vit_authors": NetworkEntry(_vit_authors, ViTAuthorsConfig, "AC-ViT (authors')", observation="crop_resized",
                                        paper_network="AC-ViT", origin="authors")}
"""The registry: name -> :class:`NetworkEntry`. A new network is its encoder module, its settings class (in
:mod:`avlib.models.config`), its entry here and its section under ``params.yaml: models``."""

ModelsConfig = make_dataclass(
    "ModelsConfig", [(name, entry.settings, field(default_factory=entry.settings)) for name, entry in NETWORKS.items()],
    bases=(SharedModelSettings,),
    namespace={"__module__": __name__, "__doc__": "``params.yaml: models``: the settings every network shares "
               "(:class:`~avlib.models.config.SharedModelSettings`) and one section per registered network."})
"""The schema of ``params.yaml: models``, built from :data:`NETWORKS`."""


def create_policy(name: str, obs_space: object, action_space: object, cfg: ModelsConfig | None = None,
                  algo: str | None = None) -> ActorCritic:
    """Build the named policy for an environment's spaces.

    Args:
        name: a key of :data:`NETWORKS`.
        obs_space: a Box of HWC images (uint8 0..255).
        action_space: a 1-D Box; the policy's Gaussian lives in [-1, 1] per dimension.
        cfg: ``params.models``; defaults when omitted.
        algo: the algorithm that trains it (``models.head: authors`` gives REINFORCE its own sigma range).

    Raises:
        ValueError: unknown name, or an observation size the network cannot take (naming the size).
    """
    from avlib.models.layers import image_shape
    from avlib.models.policy import ActorCritic, gaussian_head

    if name not in NETWORKS:
        raise ValueError(f"unknown model {name!r}; choose one of {', '.join(NETWORKS)}")
    action_dim = check_action_space(name, action_space)
    cfg = cfg or ModelsConfig()
    encoder, hidden, act = NETWORKS[name].build(*image_shape(obs_space, name), cfg)
    head = gaussian_head(cfg, action_space, algo)
    return ActorCritic(encoder, action_dim, hidden, head, act=act, precision=cfg.precision)


def check_action_space(name: str, action_space: object) -> int:
    """The action dimension of a 1-D Box, or a clear error naming the network."""
    shape = getattr(action_space, "shape", None)
    if shape is None or len(shape) != 1:
        raise ValueError(f"{name}: needs a 1-D Box action space, got {action_space}")
    return int(shape[0])
