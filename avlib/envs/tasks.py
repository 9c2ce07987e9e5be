"""The task registry: each driving task of the compendium, declared once.

A *task* is what a run drives: a simulator environment (its Gymnasium ids), the settings class of its
``params.yaml: envs.<name>`` entry, the scripted drivers that give its learning curves their reference lines,
its display name, and how long an episode is assumed to be before any run of it has been timed. Everything
else reads it from here: the parameter schema (:mod:`avlib.config`), the trainer's environment settings
(:mod:`avlib.train.envs`), the baselines (:mod:`avlib.baselines`), the estimates (:mod:`avlib.estimate`) and
Gymnasium's registry (:func:`avlib.envs.register_envs`).

Entry points and drivers are ``module:attribute`` strings, so the registry imports no simulator. Adding a task
is its environment module, one :func:`register` call here and its ``envs`` entry in ``params.yaml``.

Example:
    >>> from avlib.envs import tasks
    >>> tasks.get("vista").env_id, tasks.get("vista").title
    ('avlib/VistaLaneObstacle-v0', 'VISTA')
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from avlib.envs.racecar.config import RacecarEnvConfig
from avlib.envs.vista.config import OvertakeConfig, VistaEnvConfig


@dataclass(frozen=True)
class Environment:
    """One Gymnasium id of a task: where its class lives and its default time limit."""

    entry_point: str
    """``module:Class`` of the environment."""
    max_episode_steps: int
    """Gymnasium's time limit when the id is made without settings."""


@dataclass(frozen=True)
class Task:
    """One driving task (see the module docstring)."""

    name: str
    """Its ``params.yaml: envs`` key, and the name runs, suites and the command line use."""
    title: str
    """Display name in tables, figures and plans."""
    settings: type
    """The dataclass of its ``envs.<name>`` entry; its ``id`` field picks one of :attr:`environments`."""
    environments: Mapping[str, Environment]
    """Gymnasium id -> environment; the first is the task's default (:attr:`env_id`)."""
    drivers: Mapping[str, str] = field(default_factory=dict)
    """Scripted baselines besides the zero action: name -> ``module:factory`` (a class or function returning a
    policy with ``reset(env)`` and ``__call__(env) -> action``). ``scripted`` is drawn beside every curve."""
    assumed_steps: int = 200
    """Steps per episode the estimates assume until a run of the task has been timed."""

    def __post_init__(self) -> None:
        if not self.environments:
            raise ValueError(f"task {self.name!r}: lists no environment")
        if "zero" in self.drivers:
            raise ValueError(f"task {self.name!r}: 'zero' is every task's zero action; name the driver otherwise")

    @property
    def env_id(self) -> str:
        """The task's default Gymnasium id."""
        return next(iter(self.environments))

    def driver(self, name: str) -> Callable[[], Any]:
        """The factory of the scripted driver ``name`` (imported on use).

        Raises:
            ValueError: the task has no such driver, naming the ones it has.
        """
        if name not in self.drivers:
            raise ValueError(f"baseline {name!r} is not defined for task {self.name!r}; choose zero"
                             f"{''.join(', ' + d for d in self.drivers)}")
        module, _, attr = self.drivers[name].partition(":")
        return getattr(importlib.import_module(module), attr)


TASKS: dict[str, Task] = {}
"""The registered tasks by name, in registration order."""


def register(task: Task) -> Task:
    """Add ``task`` to :data:`TASKS` (a task already registered under its name must be the same one).

    Raises:
        ValueError: another task has the name, or claims one of its Gymnasium ids.
    """
    if task.name in TASKS and TASKS[task.name] != task:
        raise ValueError(f"task {task.name!r} is already registered differently")
    for other in TASKS.values():
        shared = set(other.environments) & set(task.environments)
        if other.name != task.name and shared:
            raise ValueError(f"task {task.name!r}: environment {sorted(shared)[0]!r} already belongs to task "
                             f"{other.name!r}")
    TASKS[task.name] = task
    return task


def get(name: str) -> Task:
    """The task registered as ``name``.

    Raises:
        ValueError: unknown name, listing the registered ones.
    """
    if name not in TASKS:
        raise ValueError(f"task {name!r} is not registered; choose one of {', '.join(TASKS)} "
                         "(avlib.envs.tasks.register adds one)")
    return TASKS[name]


def of_environment(env_id: str) -> Task | None:
    """The task one of whose Gymnasium ids is ``env_id`` (exactly), or ``None`` for an id no task lists."""
    return next((task for task in TASKS.values() if env_id in task.environments), None)


def environments() -> dict[str, Environment]:
    """Every registered Gymnasium id of every task."""
    return {env_id: env for task in TASKS.values() for env_id, env in task.environments.items()}


VISTA_OBSTACLE = "avlib/VistaLaneObstacle-v0"
VISTA_LANE = "avlib/VistaLane-v0"
VISTA_REAL_OBSTACLE = "avlib/VistaRealLaneObstacle-v0"
VISTA_OVERTAKE = "avlib/VistaOvertake-v0"
RACECAR_LANE = "avlib/RacecarLane-v0"

register(Task(
    name="vista", title="VISTA", settings=VistaEnvConfig,
    environments={
        VISTA_OBSTACLE: Environment("avlib.envs.vista.env:VistaLaneObstacleEnv", 1000),
        VISTA_LANE: Environment("avlib.envs.vista.env:VistaLaneEnv", 1000),
        # the same task on the real VISTA 2.0.6 simulator (optional extra: make vista)
        VISTA_REAL_OBSTACLE: Environment("avlib.envs.vista_real.env:VistaRealLaneObstacleEnv", 1000)},
    drivers={"scripted": "avlib.envs.vista.pursuit:VistaPursuit", "avoider": "avlib.envs.vista.pursuit:avoider"},
    assumed_steps=200))
register(Task(
    name="vista_overtake", title="VISTA overtaking", settings=OvertakeConfig,
    environments={VISTA_OVERTAKE: Environment("avlib.envs.vista.overtake:VistaOvertakeEnv", 1000)},
    drivers={"scripted": "avlib.envs.vista.pursuit:VistaOvertaker",
             "lane_follower": "avlib.envs.vista.pursuit:VistaPursuit"},
    assumed_steps=200))
register(Task(
    name="racecar", title="Racecar", settings=RacecarEnvConfig,
    environments={RACECAR_LANE: Environment("avlib.envs.racecar.env:RacecarLaneEnv", 3000)},
    drivers={"scripted": "avlib.envs.racecar.driver:RacecarPursuit"},
    assumed_steps=600))
