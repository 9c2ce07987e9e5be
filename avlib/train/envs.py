"""Environments for training: observation settings per model, worker vectors, action scaling.

The trainer is environment-agnostic: it gets a Gymnasium id plus keyword arguments; only
:func:`env_kwargs` knows which settings a task (:mod:`avlib.envs.tasks`) takes and which observation it must
produce for which network.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import avlib  # noqa: F401 - registers the avlib ids inside subprocess workers
from avlib import paths
from avlib.models import NETWORKS
from avlib.schema import to_data

if TYPE_CHECKING:
    import gymnasium

    from avlib.config import Params


def env_kwargs(task: str | None, model: str, params: Params, traces: list[str | Path] | None = None) -> dict[str, Any]:
    """Keyword arguments of ``gymnasium.make`` for training ``model`` on ``task`` (its ``params.envs`` entry).

    Every task takes its settings as keyword arguments, its own time limit included (Racecar derives its distance
    reward from it); the profile's cap on episode length goes to the TimeLimit wrapper instead (see
    :func:`max_episode_steps`), so it shortens episodes without changing the reward scale. A trace-driven task
    (the VISTA-style ones) also gets its traces and the observation the network needs (the network's
    ``observation`` in :data:`avlib.models.NETWORKS`: the 70x310 ROI, the ViT's 144x144 square, or the authors'
    resized crop). ``task`` ``None`` (an environment no task lists: a user's or a test's) gets none.

    Args:
        task: a registered task's name (:mod:`avlib.envs.tasks`), or ``None``.
        model: a registered network's name (:data:`avlib.models.NETWORKS`).
        params: the experiment parameters.
        traces: trace folders; default the hard trace ``params.traces.hard_trace`` of the recorded traces.
    """

    if task is None:
        return {}
    settings = params.envs[task]
    kwargs = {k: v for k, v in to_data(settings).items() if k != "id"}
    if getattr(settings, "trace_driven", False):
        folders = traces or [paths.SYNTHETIC_TRACES / params.traces.hard_trace]
        return {"trace_paths": [paths.portable(t) for t in folders], "obs": NETWORKS[model].observation, **kwargs}
    return kwargs  # includes image_size, the camera resolution the ResNet50 sees


def portable_env_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """``kwargs`` as a run stores them: ``trace_paths`` relative to the project root when under it (see
    :func:`avlib.paths.portable`), so a checkpoint works from any folder and in any checkout."""

    if not isinstance(kwargs.get("trace_paths"), list | tuple):
        return dict(kwargs)
    return {**kwargs, "trace_paths": [paths.portable(t) for t in kwargs["trace_paths"]]}


def resolved_env_kwargs(kwargs: dict[str, Any]) -> dict[str, Any]:
    """The constructor arguments of stored ``kwargs``: relative ``trace_paths`` resolved under the project root."""

    if not isinstance(kwargs.get("trace_paths"), list | tuple):
        return dict(kwargs)
    return {**kwargs, "trace_paths": [str(paths.resolve(t)) for t in kwargs["trace_paths"]]}


def missing_traces(kwargs: dict[str, Any]) -> list[str]:
    """The resolved ``trace_paths`` of stored ``kwargs`` that do not exist."""
    return [t for t in resolved_env_kwargs(kwargs).get("trace_paths", []) if not Path(t).exists()]


def max_episode_steps(task: str | None, params: Params) -> int | None:
    """The time limit of ``task``'s runs: its ``params.envs`` entry capped by the profile (``None``: no task, or a
    task without one, ``max_episode_steps: null``, under a profile without a cap)."""
    if task is None:
        return None
    limit, cap = params.envs[task].max_episode_steps, params.budget.max_episode_steps
    return min(v for v in (limit, cap) if v is not None) if (limit, cap) != (None, None) else None


def parse_env_kwargs(text: str | None) -> dict:
    """The ``--env-kwargs`` JSON object (plain data only)."""
    if not text:
        return {}
    import json

    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"--env-kwargs: {text!r} is not valid JSON ({exc.msg})") from None
    if not isinstance(value, dict):
        raise ValueError(f"--env-kwargs: {text!r} must be a JSON object")
    return value


def env_factory(env_id: str, kwargs: dict[str, Any], max_steps: int | None) -> Callable[[], gymnasium.Env]:
    """A thunk that makes one environment instance (module-level, so subprocess workers can build it)."""
    return _Factory(env_id, dict(kwargs), max_steps)


class _Factory:
    def __init__(self, env_id: str, kwargs: dict[str, Any], max_steps: int | None) -> None:
        self.env_id, self.kwargs, self.max_steps = env_id, kwargs, max_steps

    def __call__(self) -> gymnasium.Env:
        return make_env(self.env_id, self.kwargs, self.max_steps)


def make_env(env_id: str, kwargs: dict[str, Any], max_steps: int | None, **make_kwargs: Any) -> gymnasium.Env:
    """``gymnasium.make`` with ``kwargs`` passed to the env's constructor *as given* and the TimeLimit at ``max_steps``.

    ``gymnasium.make(id, max_episode_steps=N, **kwargs)`` would take a ``max_episode_steps`` in ``kwargs`` for its
    own wrapper; building the spec with the kwargs in it hands the env its task time limit (which Racecar's reward
    scale depends on) while the wrapper applies ``max_steps`` (the profile's cap). Without ``max_steps`` the
    wrapper takes the task's own limit from ``kwargs["max_episode_steps"]`` when given there (``None``: no wrapper,
    no cap), else the registered one. ``make_kwargs`` (e.g. ``render_mode``) go to ``gymnasium.make``.
    """
    import dataclasses
    import importlib

    import gymnasium

    try:
        module, _, name = env_id.rpartition(":")
        if module:  # Gymnasium's "module:id" form: the module registers the id when imported
            importlib.import_module(module)
        spec = gymnasium.spec(name)
        limit = max_steps if max_steps is not None else kwargs.get("max_episode_steps", spec.max_episode_steps)
        spec = dataclasses.replace(spec, kwargs={**spec.kwargs, **resolved_env_kwargs(kwargs)}, max_episode_steps=limit)
        return gymnasium.make(spec, **make_kwargs)
    except (gymnasium.error.Error, TypeError, ImportError) as exc:
        raise ValueError(f"cannot make environment {env_id!r} with {kwargs}: {exc}") from None


def probe_spaces(factory: Callable[[], gymnasium.Env]) -> tuple[gymnasium.Space, gymnasium.Space]:
    """``(observation_space, action_space)`` of the env ``factory`` builds, from one instance closed right after."""
    env = factory()
    try:
        return env.observation_space, env.action_space
    finally:
        env.close()


def make_vector_env(factory: Callable[[], gymnasium.Env], num_envs: int, mode: str = "sync") -> gymnasium.vector.VectorEnv:
    """``num_envs`` workers with same-step autoreset (the final observation arrives in ``info``).

    Args:
        factory: builds one environment.
        num_envs: workers; one worker always runs in-process.
        mode: ``async`` (subprocesses, the default for A2C on the real simulators) or ``sync``.
    """
    from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

    if mode not in ("async", "sync"):
        raise ValueError(f"vector mode {mode!r} is not allowed; choose async or sync")
    if mode == "async" and num_envs > 1:
        return AsyncVectorEnv([factory] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP, worker=_quiet_worker)
    return SyncVectorEnv([factory] * num_envs, autoreset_mode=AutoresetMode.SAME_STEP)


def _quiet_worker(*args: Any) -> None:
    """Gymnasium's async worker, deaf to SIGINT.

    Ctrl-C reaches the whole process group; the trainer (the parent) handles it and closes the workers, which
    would otherwise die mid-step with a KeyboardInterrupt and BrokenPipeError traceback each.
    """
    import signal

    from gymnasium.vector.async_vector_env import _async_worker

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _async_worker(*args)


class ActionScaler:
    """Maps the policy's [-1, 1] action to the environment's Box bounds (clipped), unbounded dims unchanged."""

    def __init__(self, space: gymnasium.spaces.Box) -> None:
        low, high = np.asarray(space.low, np.float64), np.asarray(space.high, np.float64)
        self.bounded = np.isfinite(low) & np.isfinite(high)
        self.low, self.high = np.where(self.bounded, low, -1.0), np.where(self.bounded, high, 1.0)
        self.dtype = space.dtype

    def __call__(self, action: np.ndarray) -> np.ndarray:
        """Environment action for a (batch of) normalized action(s)."""
        scaled = self.low + (np.clip(action, -1.0, 1.0) + 1.0) * 0.5 * (self.high - self.low)
        return np.where(self.bounded, scaled, action).astype(self.dtype)
