"""Algorithms by name: ``create_algorithm(name, policy, params.algos, lr)`` for the on-policy ``reinforce``, ``a2c``,
``ppo`` and the off-policy ``sac``, ``td3``, ``ddpg``.

Adding an algorithm is one module (a subclass of :class:`~avlib.algos.on_policy.OnPolicyAlgorithm` or
:class:`~avlib.algos.off_policy.OffPolicyAlgorithm`), its entry here, and its config section in
:class:`~avlib.algos.config.AlgosConfig`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from torch import nn

    from avlib.algos.base import Algorithm
    from avlib.algos.config import AlgosConfig

ALGORITHMS = {"reinforce": "avlib.algos.reinforce:Reinforce", "a2c": "avlib.algos.a2c:A2C", "ppo": "avlib.algos.ppo:PPO",
              "sac": "avlib.algos.sac:SAC", "td3": "avlib.algos.td3:TD3", "ddpg": "avlib.algos.ddpg:DDPG"}
"""The registry: name -> ``module:class`` (imported on use, so the CLI stays light)."""


def algorithm_class(name: str) -> type[Algorithm]:
    """The class registered as ``name``.

    Raises:
        ValueError: unknown name.
    """
    import importlib

    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}")
    module, cls = ALGORITHMS[name].split(":")
    return getattr(importlib.import_module(module), cls)


def create_algorithm(name: str, policy: nn.Module, cfg: AlgosConfig, lr: float, clip_grad: bool = True) -> Algorithm:
    """Build the named algorithm around ``policy`` (from its :meth:`~avlib.algos.base.Algorithm.build_networks`)
    with its section of ``params.algos``.

    ``clip_grad``: clip the gradient norm at the section's ``max_grad_norm`` (see ``models.clip_grad``).

    Raises:
        ValueError: unknown name.
    """
    return algorithm_class(name)(policy, getattr(cfg, name), lr, clip_grad)
