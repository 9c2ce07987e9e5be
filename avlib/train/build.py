"""Building a run's parts from its :class:`~avlib.train.RunSpec`: the one builder of the trainer, the training
benchmark and :func:`avlib.rollout.load_policy` (which rebuilds a policy from the spec in a checkpoint)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import torch

from avlib import seeding
from avlib.algos import create_algorithm
from avlib.models import create_policy
from avlib.train.collect import Collector
from avlib.train.envs import env_factory, make_vector_env, probe_spaces

if TYPE_CHECKING:
    from avlib.algos.base import Algorithm
    from avlib.models.policy import ActorCritic
    from avlib.train.spec import RunSpec

MAX_CHECKPOINT_PARAMS = 100_000_000
"""The most policy parameters a checkpoint's spec may ask for (0.4 GB of float32 weights; the paper's networks have
at most 25 M, ResNet50's). Counted on PyTorch's ``meta`` device, which allocates nothing, before the policy is built,
so a hostile or damaged spec cannot make :func:`avlib.rollout.load_policy` allocate gigabytes."""


def policy_parameters(spec: RunSpec, obs_space: Any, act_space: Any) -> int:
    """How many parameters the spec's policy has for these spaces, counted without allocating them."""
    with torch.device("meta"):
        policy = create_policy(spec.model, obs_space, act_space, spec.models)
    return sum(p.numel() for p in policy.parameters())


def build_policy(spec: RunSpec, obs_space: Any, act_space: Any, device: torch.device,
                 max_params: int | None = None) -> ActorCritic:
    """The spec's policy for the environment's spaces, on ``device``.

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
    return create_policy(spec.model, obs_space, act_space, spec.models).to(device)


def build_learner(spec: RunSpec, device: torch.device) -> tuple[Callable[[], Any], Algorithm]:
    """Seed the run, then build its environment factory and its algorithm around a fresh policy.

    Returns:
        ``(factory, algo)``: the thunk that makes one environment, and the algorithm with its policy on ``device``.
    """
    seeding.seed_everything(spec.seed, spec.deterministic)
    factory = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)
    policy = build_policy(spec, *probe_spaces(factory), device)
    return factory, create_algorithm(spec.algo, policy, spec.algos, spec.lr, spec.clip_grad)


def build_collector(spec: RunSpec, factory: Callable[[], Any], algo: Algorithm, device: torch.device) -> Collector:
    """The training workers (async subprocesses for A2C when ``algos.a2c.vector`` says so) and their collector."""
    mode = spec.algos.a2c.vector if spec.algo == "a2c" else "sync"
    return Collector(make_vector_env(factory, algo.num_envs, mode), algo, spec.seed, device)
