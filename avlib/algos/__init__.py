"""Algorithms by name: ``create_algorithm("reinforce" | "a2c" | "ppo", policy, params.algos, lr)``."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from avlib.algos.base import Algorithm
    from avlib.algos.config import AlgosConfig
    from avlib.models.policy import ActorCritic

ALGORITHMS = {"reinforce": "avlib.algos.reinforce:Reinforce", "a2c": "avlib.algos.a2c:A2C", "ppo": "avlib.algos.ppo:PPO"}
"""The registry: name -> ``module:class`` (imported on use, so the CLI stays light)."""


def create_algorithm(name: str, policy: ActorCritic, cfg: AlgosConfig, lr: float, clip_grad: bool = True) -> Algorithm:
    """Build the named algorithm around ``policy`` with its section of ``params.algos``.

    ``clip_grad``: clip the gradient norm at the section's ``max_grad_norm`` (see ``models.clip_grad``).

    Raises:
        ValueError: unknown name.
    """
    import importlib

    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}")
    module, cls = ALGORITHMS[name].split(":")
    return getattr(importlib.import_module(module), cls)(policy, getattr(cfg, name), lr, clip_grad)
