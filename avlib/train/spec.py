"""A run's full description: everything a run is a pure function of, resolved from ``params.yaml``."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from avlib.algos import ALGORITHMS, AlgosConfig
from avlib.config import Experiment, Protocol
from avlib.envs import tasks
from avlib.models import NETWORKS, ModelsConfig
from avlib.schema import from_data, to_data

if TYPE_CHECKING:
    from avlib.config import Params, Protocol


@dataclass
class RunIdentity:
    """What names a run: environment, algorithm, network, seed, budget and learning rate."""

    env_id: str
    algo: str
    model: str
    seed: int
    episodes: int
    lr: float


@dataclass
class StoredSpec(RunIdentity):
    """The types of :meth:`RunSpec.to_data`'s keys, to validate a spec read back from a file."""

    env_kwargs: dict[str, Any]
    max_episode_steps: int | None
    algo_config: dict[str, Any]
    model_config: dict[str, Any]
    policy_head: dict[str, Any]
    protocol: dict[str, Any]
    deterministic: bool
    task: str | None = None
    """Absent from specs written before tasks were registered: the task whose ids include ``env_id``."""


@dataclass
class RunSpec(RunIdentity):
    """One (env, algorithm, model, seed, parameters) run; stored in ``run.json`` and the checkpoint."""

    task: str | None = None
    """The registered task (:mod:`avlib.envs.tasks`) whose settings ``env_kwargs`` hold; ``None`` for an
    environment no task lists (a user's or a test's), which gets no settings."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int | None = None
    algos: AlgosConfig = field(default_factory=AlgosConfig)
    models: ModelsConfig = field(default_factory=ModelsConfig)
    protocol: Protocol | None = None
    deterministic: bool = True

    def __post_init__(self) -> None:
        if self.algo not in ALGORITHMS:
            raise ValueError(f"--algo {self.algo!r} is unknown; choose one of {', '.join(ALGORITHMS)}")
        if self.model not in NETWORKS:
            raise ValueError(f"--model {self.model!r} is unknown; choose one of {', '.join(NETWORKS)}")
        if self.episodes < 1:
            raise ValueError(f"--episodes {self.episodes} must be at least 1")
        self.protocol = self.protocol or Protocol()
        workers = getattr(self.algos, self.algo).num_envs
        if self.episodes * workers > self.protocol.eval_seed_offset:
            raise ValueError(f"{self.episodes} episodes x {workers} workers would reuse evaluation seeds; raise "
                             f"protocol.eval_seed_offset above {self.episodes * workers}")

    @property
    def clip_grad(self) -> bool:
        """Whether this run's updates clip the gradient norm (``models.clip_grad`` lists the network)."""
        return self.model in self.models.clip_grad

    def to_data(self) -> dict[str, Any]:
        """Plain data (JSON/YAML-ready, and loadable with ``torch.load(weights_only=True)``)."""
        return {"task": self.task, "env_id": self.env_id, "algo": self.algo, "model": self.model, "seed": self.seed,
                "episodes": self.episodes, "lr": self.lr, "env_kwargs": to_data(self.env_kwargs),
                "max_episode_steps": self.max_episode_steps, "algo_config": to_data(getattr(self.algos, self.algo)),
                "model_config": to_data(getattr(self.models, self.model)),
                "policy_head": {"init_sigma": self.models.init_sigma, "min_sigma": self.models.min_sigma,
                                "precision": self.models.precision, "clip_grad": list(self.models.clip_grad),
                                "head": self.models.head, "authors_head": to_data(self.models.authors_head)},
                "protocol": to_data(self.protocol), "deterministic": self.deterministic}

    @classmethod
    def from_data(cls, data: Any, where: str = "spec") -> RunSpec:
        """The spec :meth:`to_data` wrote, every key and value checked.

        Raises:
            ValueError: a missing or unknown key, or a value of the wrong type or out of range (naming ``where.key``).
        """

        stored = from_data(StoredSpec, data, where)
        algos = from_data(AlgosConfig, {stored.algo: stored.algo_config}, f"{where}.algo_config")
        models = from_data(ModelsConfig, {stored.model: stored.model_config, **stored.policy_head}, f"{where}.model_config")
        protocol = from_data(Protocol, stored.protocol, f"{where}.protocol")
        if stored.task is None:
            known = tasks.of_environment(stored.env_id)
            stored.task = known.name if known else None
        elif stored.task not in tasks.TASKS:
            raise ValueError(f"{where}.task: {stored.task!r} is not a registered task ({', '.join(tasks.TASKS)})")
        if stored.task is not None:  # task settings added since the spec was written take their defaults
            defaults = to_data(tasks.get(stored.task).settings())
            defaults.pop("id")
            stored.env_kwargs = {**{k: v for k, v in defaults.items() if k not in stored.env_kwargs}, **stored.env_kwargs}
        return cls(task=stored.task, env_id=stored.env_id, algo=stored.algo, model=stored.model, seed=stored.seed,
                   episodes=stored.episodes, lr=stored.lr, env_kwargs=stored.env_kwargs,
                   max_episode_steps=stored.max_episode_steps, algos=algos, models=models, protocol=protocol,
                   deterministic=stored.deterministic)


def experiment_lr(params: Params, task: str | None, algo: str, model: str, suite: str | None = None) -> float:
    """Learning rate of (algo, model) from ``params.experiments``: the suite's first (when one is named), then the
    task's, then any task's."""

    # stable sort: the suite's own entries first, then the task's, each in file order
    ordered = sorted(params.experiments, key=lambda exp: (suite is not None and exp.suite != suite, exp.task != task))
    for exp in ordered:
        if (exp.algo, exp.model) == (algo, model):
            return exp.lr
    return next(f.default for f in fields(Experiment) if f.name == "lr")  # the schema default


def run_spec(params: Params, env_id: str, algo: str, model: str, seed: int, episodes: int | None = None,
             traces: list[str | Path] | None = None, lr: float | None = None,
             env_kwargs: dict[str, Any] | None = None, task: str | None = None,
             suite: str | None = None) -> RunSpec:
    """Resolve a run from parameters; explicit arguments override what ``params`` says.

    Args:
        params: the experiment parameters (``avlib.config.load()``).
        env_id: Gymnasium id.
        algo, model: registry names.
        seed: the run's seed.
        episodes: training episodes; default the budget of the suite named after the task.
        traces: VISTA trace folders (default the hard trace).
        lr: learning rate; default from ``params.experiments`` (:func:`experiment_lr`, ``suite``'s entry first).
        env_kwargs: extra ``gymnasium.make`` arguments, merged over the task's settings and the model's observation.
        task: the registered task whose settings the run takes; default the task that lists ``env_id`` (none for
            an id no task lists).
        suite: the suite whose configuration's learning rate is the default (``params`` should then be
            ``params.for_suite(suite)``).

    Raises:
        ValueError: ``task`` is not registered or does not list ``env_id``; no budget for the run.
    """
    from avlib.train.envs import env_kwargs as task_env_kwargs
    from avlib.train.envs import max_episode_steps, portable_env_kwargs

    if task is None:
        known = tasks.of_environment(env_id)
        task = known.name if known else None
    elif env_id not in tasks.get(task).environments:
        raise ValueError(f"environment {env_id!r} is not one of task {task!r}'s "
                         f"({', '.join(tasks.get(task).environments)})")
    if episodes is None:
        if task is None or task not in params.suites:
            raise ValueError(f"--episodes is required for {env_id!r}: no suite named after its task sets an "
                             f"episode budget for profile {params.profile!r}")
        episodes = params.episodes(task)
    kwargs = portable_env_kwargs({**task_env_kwargs(task, model, params, traces), **(env_kwargs or {})})
    return RunSpec(env_id=env_id, algo=algo, model=model, seed=seed, episodes=episodes,
                   lr=lr if lr is not None else experiment_lr(params, task, algo, model, suite), task=task, env_kwargs=kwargs,
                   max_episode_steps=max_episode_steps(task, params), algos=params.algos, models=params.models,
                   protocol=params.protocol)
