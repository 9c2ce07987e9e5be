"""Algorithms by name: ``create_algorithm(name, policy, params.algos, lr)`` for the on-policy ``reinforce``, ``a2c``,
``ppo`` and the off-policy ``sac``, ``td3``, ``ddpg``.

Adding an algorithm is one module (a subclass of :class:`~avlib.algos.on_policy.OnPolicyAlgorithm` or
:class:`~avlib.algos.off_policy.OffPolicyAlgorithm`) with its settings class (in :mod:`avlib.algos.config`), its
entry in :data:`ALGORITHMS`, and its section in ``params.yaml: algos``. The registry is the one list of names:
:class:`AlgosConfig` (the schema of ``params.yaml: algos``), the parameter checks, the tables' names and the
figures' colours all come from it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, make_dataclass
from typing import TYPE_CHECKING

from avlib.algos.config import A2CConfig, DDPGConfig, PPOConfig, ReinforceConfig, SACConfig, TD3Config

if TYPE_CHECKING:
    from torch import nn

    from avlib.algos.base import Algorithm


@dataclass(frozen=True)
class AlgorithmEntry:
    """One registered algorithm."""

    cls: str
    """``module:class`` of its implementation (imported on use, so the CLI stays light)."""
    settings: type
    """The dataclass of its ``params.yaml: algos.<name>`` section."""
    title: str
    """Its name in tables and figures."""
    color: str
    """Its line colour in figures."""


ALGORITHMS = {
    "reinforce": AlgorithmEntry("avlib.algos.reinforce:Reinforce", ReinforceConfig, "REINFORCE", "#2ca02c"),
    "a2c": AlgorithmEntry("avlib.algos.a2c:A2C", A2CConfig, "A2C", "#d62728"),
    "ppo": AlgorithmEntry("avlib.algos.ppo:PPO", PPOConfig, "PPO", "#1f77b4"),
    "sac": AlgorithmEntry("avlib.algos.sac:SAC", SACConfig, "SAC", "#ff7f0e"),
    "td3": AlgorithmEntry("avlib.algos.td3:TD3", TD3Config, "TD3", "#17becf"),
    "ddpg": AlgorithmEntry("avlib.algos.ddpg:DDPG", DDPGConfig, "DDPG", "#bcbd22"),
}
"""The registry: name -> :class:`AlgorithmEntry`."""

AlgosConfig = make_dataclass(
    "AlgosConfig", [(name, entry.settings, field(default_factory=entry.settings)) for name, entry in ALGORITHMS.items()],
    namespace={"__module__": __name__, "__doc__": "``params.yaml: algos``: one section per registered algorithm."})
"""The schema of ``params.yaml: algos``, one field per entry of :data:`ALGORITHMS` (built from it)."""


def algorithm_class(name: str) -> type[Algorithm]:
    """The class registered as ``name``.

    Raises:
        ValueError: unknown name.
    """
    import importlib

    if name not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {', '.join(ALGORITHMS)}")
    module, cls = ALGORITHMS[name].cls.split(":")
    return getattr(importlib.import_module(module), cls)


def create_algorithm(name: str, policy: nn.Module, cfg: AlgosConfig, lr: float, clip_grad: bool = True) -> Algorithm:
    """Build the named algorithm around ``policy`` (from its :meth:`~avlib.algos.base.Algorithm.build_networks`)
    with its section of ``params.algos``.

    ``clip_grad``: clip the gradient norm at the section's ``max_grad_norm`` (see ``models.clip_grad``).

    Raises:
        ValueError: unknown name.
    """
    return algorithm_class(name)(policy, getattr(cfg, name), lr, clip_grad)
