"""Building a run's parts from its :class:`~avlib.train.RunSpec`: the one builder of the trainer, the training
benchmark and :func:`avlib.rollout.load_policy` (which rebuilds a policy from the spec in a checkpoint)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import torch

from avlib import seeding
from avlib.algos import algorithm_class, create_algorithm
from avlib.train.envs import env_factory, make_vector_env, probe_spaces

if TYPE_CHECKING:
    from torch import nn

    from avlib.algos.base import Algorithm
    from avlib.train.spec import RunSpec

COLLECTORS = {"rollout": "avlib.train.collect:RolloutCollector", "replay": "avlib.train.collect_replay:ReplayCollector"}
"""What an algorithm's ``collector`` names -> ``module:class``."""

MAX_CHECKPOINT_PARAMS = 100_000_000
"""The most policy parameters a checkpoint's spec may ask for (0.4 GB of float32 weights; the paper's networks have
at most 25 M, ResNet50's). Counted on PyTorch's ``meta`` device, which allocates nothing, before the policy is built,
so a hostile or damaged spec cannot make :func:`avlib.rollout.load_policy` allocate gigabytes."""


def create_networks(spec: RunSpec, obs_space: Any, act_space: Any) -> nn.Module:
    """The networks the spec's algorithm trains, with the spec's image encoder (on the default device)."""
    return algorithm_class(spec.algo).build_networks(spec.model, obs_space, act_space, spec.models,
                                                     getattr(spec.algos, spec.algo))


def policy_parameters(spec: RunSpec, obs_space: Any, act_space: Any) -> int:
    """How many parameters the spec's networks have for these spaces, counted without allocating them."""
    with torch.device("meta"):
        policy = create_networks(spec, obs_space, act_space)
    return sum(p.numel() for p in policy.parameters())


def build_policy(spec: RunSpec, obs_space: Any, act_space: Any, device: torch.device,
                 max_params: int | None = None) -> nn.Module:
    """The spec's networks for the environment's spaces, on ``device`` (a policy with ``mean_action``).

    Args:
        max_params: refuse a policy above this many parameters (for specs read from files).

    Raises:
        ValueError: above ``max_params`` (naming the size and the spec keys that set it).
    """
    if max_params is not None:
        n = policy_parameters(spec, obs_space, act_space)
        if n > max_params:
            raise ValueError(f"spec.model_config asks for a {spec.model} of {n:,} parameters, above the limit of "
                             f"{max_params:,} (avlib.train.build.MAX_CHECKPOINT_PARAMS); the file is damaged or was "
                             f"edited (raise the limit only for a file you trust)")
    return create_networks(spec, obs_space, act_space).to(device)


def build_learner(spec: RunSpec, device: torch.device) -> tuple[Callable[[], Any], Algorithm]:
    """Seed the run, then build its environment factory and its algorithm around a fresh policy.

    Returns:
        ``(factory, algo)``: the thunk that makes one environment, and the algorithm with its policy on ``device``.
    """
    seeding.seed_everything(spec.seed, spec.deterministic)
    factory = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)
    policy = build_policy(spec, *probe_spaces(factory), device)
    return factory, create_algorithm(spec.algo, policy, spec.algos, spec.lr, spec.clip_grad)


def build_collector(spec: RunSpec, factory: Callable[[], Any], algo: Algorithm, device: torch.device) -> Any:
    """The training workers (as many as the algorithm's config section says, in subprocesses where its ``vector``
    says ``async``) and the collector the algorithm names."""
    import importlib

    module, cls = COLLECTORS[algo.collector].split(":")
    cfg = getattr(spec.algos, spec.algo)
    envs = make_vector_env(factory, cfg.num_envs, cfg.vector)
    try:
        return getattr(importlib.import_module(module), cls)(envs, algo, spec.seed, device)
    except BaseException:
        envs.close()
        raise
