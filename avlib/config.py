"""The experiment configuration: ``params.yaml`` mirrored by typed dataclasses.

Every experiment parameter lives in ``params.yaml`` (pure data, DVC tracks it); this module is its schema.
:func:`load` validates a file and returns :class:`Params`; a protocol *profile* (``paper``, ``quick``,
``smoke``) selects episode budgets and seeds without editing any other key.

Example:
    >>> from avlib import config
    >>> params = config.load()                      # paths.ROOT / "params.yaml"
    >>> params.episodes("vista"), params.budget.seeds
    (250, [0, 1, 2, 3])
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from avlib import paths
from avlib.algos import ALGORITHMS, AlgosConfig
from avlib.analysis.config import AnalysisConfig
from avlib.envs import tasks
from avlib.envs.vista.config import TracesConfig
from avlib.models import NETWORKS, ModelsConfig
from avlib.schema import ParamsError, bounded, compose_yaml, from_data, merged, quote, read_yaml, to_data


@dataclass
class Profile:
    """Seeds, trace length and episode cap of one protocol profile (each suite's episode budget per profile lives
    in ``suites.<suite>.episodes``)."""

    seeds: list[int] = bounded([0, 1, 2, 3], 0, 2**31 - 1, doc="seeds (trials) per configuration")
    trace_seconds: float = bounded(60.0, 1.0, 3600.0, doc="length of each recorded trace in s")
    max_episode_steps: int | None = bounded(None, 1, 1_000_000, doc="cap on every env's time limit (null: the env's own)")

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ParamsError("seeds: [] must list at least one seed")
        if len(set(self.seeds)) != len(self.seeds):
            raise ParamsError(f"seeds: {quote(self.seeds)} lists a seed twice")


def _default_profiles() -> dict[str, Profile]:
    return {
        "paper": Profile(),
        "quick": Profile(seeds=[0, 1], trace_seconds=20.0, max_episode_steps=100),
        "smoke": Profile(seeds=[0, 1], trace_seconds=10.0, max_episode_steps=60),
    }


SUITE_WIDE_PROTOCOL = ("trials", "threads")
"""The ``protocol`` keys one suite cannot change: the DVC matrix's trial slots and the trainer's CPU threads."""


@dataclass
class SuiteOverrides:
    """Settings merged over the top-level ones for one suite's runs and baselines, each section a partial mapping
    of its top-level block: ``env`` over the suite's task's ``envs`` entry, ``algos``, ``models`` and ``protocol``
    over theirs. A suite can thus follow another reading of the paper (the ``vista`` suite: the authors' scripts)
    while every other suite, and its committed runs, keeps the top-level settings."""

    env: dict[str, Any] = field(default_factory=dict)
    algos: dict[str, Any] = field(default_factory=dict)
    models: dict[str, Any] = field(default_factory=dict)
    protocol: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in SUITE_WIDE_PROTOCOL:
            if key in self.protocol:
                raise ParamsError(f"protocol.{key}: one value serves every suite; set it in protocol.{key}")


@dataclass
class SuiteConfig:
    """A set of runs analysed together: one task (the ``envs`` entry its experiments are listed under) with its own
    overrides of the settings, an episode budget per profile and a convergence bar. Runs go to
    ``data/runs/<suite>``, baselines to ``data/baselines/<suite>.csv``."""

    episodes: dict[str, int] = bounded({"paper": 250, "quick": 6, "smoke": 2}, 0, 100_000,
                                       doc="training episodes per run, per profile (0: the profile skips the suite)")
    convergence_bar: float = bounded(100.0, None, None, doc="cumulative eval reward that counts as converged (the "
                                     "same fraction of a scripted driver's return as the paper's 100 on VISTA)")
    overrides: SuiteOverrides = field(default_factory=SuiteOverrides)
    """Settings merged over the top-level ones for this suite's runs (e.g. ``{env: {reward: well_posed}}``)."""
    title: str | None = None
    """Display name in tables, figures and the paper README (null: the suite's name in capitals)."""


@dataclass
class Experiment:
    """One configuration of the protocol: an (algorithm, network) pair and its learning rate, on a task, in a suite."""

    task: str
    """The registered task (:mod:`avlib.envs.tasks`, its ``envs`` entry) the configuration trains on."""
    suite: str
    """The ``suites`` entry the configuration's runs belong to (all runs of a suite train on one task)."""
    algo: str
    """A registered algorithm (:data:`avlib.algos.ALGORITHMS`)."""
    model: str
    """A registered network (:data:`avlib.models.NETWORKS`)."""
    lr: float = bounded(5e-5, 0.0, 1.0, lo_open=True, doc="Adam learning rate")
    substitute_for: str | None = None
    """The registered network ``model`` stands in for (e.g. ``cnn_authors``, where the authors' network is a GPU
    job): every table and figure then labels the configuration a substitute. ``None``: it runs its own network."""

    def __post_init__(self) -> None:
        named = [("algo", self.algo, ALGORITHMS), ("model", self.model, NETWORKS)]
        if self.substitute_for is not None:
            named.append(("substitute_for", self.substitute_for, NETWORKS))
        for key, value, registry in named:
            if value not in registry:
                raise ParamsError(f"{key}: {quote(value)} is not registered; choose one of {', '.join(registry)}")

    @property
    def name(self) -> str:
        """``<algo>-<model>``, the configuration's name in run folders and tables."""
        return f"{self.algo}-{self.model}"


def _default_envs() -> dict[str, Any]:
    return {name: task.settings() for name, task in tasks.TASKS.items()}


@dataclass
class Protocol:
    """Algorithm 1: train one episode, then evaluate the current policy for one episode."""

    rows: Literal["evaluation", "authors"] = "evaluation"
    """What each ``episodes.csv`` row logs, in ``eval_return``: ``evaluation`` (Algorithm 1: after each training
    episode, the mean return of ``eval_episodes`` mean-action evaluation episodes) or ``authors`` (the authors' result
    logs, per algorithm: PPO the training episode's return under sampled actions, its first episode not logged;
    REINFORCE 1 + that return; A2C, after every update of ``n_steps`` vector steps, the mean return of
    ``test_episodes`` test episodes under sampled actions). A run's ``episodes`` counts rows (A2C: updates)."""
    test_episodes: int = bounded(1, 1, 1000, doc="test episodes after each update under rows: authors (A2C; the "
                                 "authors' DRIVE-Sim 19f694e a2c/a2c.py num_test: 1, the CNN script before it: 5)")
    eval_episodes: int = bounded(1, 1, 1000, doc="evaluation episodes after each training episode")
    eval_seed_offset: int = bounded(10_000, 0, 2**30, doc="evaluation seeds are disjoint from training seeds")
    trials: list[int] = bounded([0, 1, 2, 3], 0, 63, doc="trial slots of the DVC matrix; trial k uses the profile's k-th seed")
    checkpoint_every: int = bounded(10, 1, 100000, doc="episodes between checkpoints")
    threads: int = bounded(1, 1, 256, doc="torch CPU threads per training stage: one, so results are bit-identical "
                           "on any machine and the runner trains one trial per core")


@dataclass
class Params:
    """The whole of ``params.yaml``."""

    profile: str = "paper"
    """Active protocol profile; a key of ``profiles``."""
    profiles: dict[str, Profile] = field(default_factory=_default_profiles)
    """Episode budgets and seeds per profile."""
    protocol: Protocol = field(default_factory=Protocol)
    traces: TracesConfig = field(default_factory=TracesConfig)
    envs: dict[str, Any] = field(default_factory=_default_envs)
    """The settings of each registered task (:mod:`avlib.envs.tasks`), by task name: an instance of the task's
    settings class; a task the file leaves out takes its defaults."""
    models: ModelsConfig = field(default_factory=ModelsConfig)
    algos: AlgosConfig = field(default_factory=AlgosConfig)
    suites: dict[str, SuiteConfig] = field(default_factory=dict)
    """The suites, in the order tables list them (``params.yaml`` holds the shipped ones)."""
    experiments: list[Experiment] = field(default_factory=list)
    """The configurations to train, each naming its task and suite. One list of mappings, so DVC's ``matrix``
    hands each training stage its entry (``${item.exp.algo}``) and the stage can declare exactly the parameters
    it reads (``envs.${item.exp.task}``)."""
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    """Final-performance window, bootstrap settings and figure band of the analysis stage."""

    def __post_init__(self) -> None:
        if self.profile not in self.profiles:
            choices = quote(", ".join(self.profiles))[1:-1]
            raise ParamsError(f"profile: {quote(self.profile)} is not defined; choose one of {choices}")
        _check_clip_grad(self.models, "models")
        for name, prof in self.profiles.items():
            if len(prof.seeds) > len(self.protocol.trials):
                raise ParamsError(f"profiles.{name}.seeds: {quote(prof.seeds)} has more seeds than protocol.trials "
                                  f"({len(self.protocol.trials)} slots); add slots or drop seeds")
        names = [r.name for r in self.traces.recordings]
        if self.traces.hard_trace not in names:
            raise ParamsError(f"traces.hard_trace: {quote(self.traces.hard_trace)} is not one of the recordings "
                              f"{quote(names)}")
        for name, suite in self.suites.items():
            missing = [p for p in self.profiles if p not in suite.episodes]
            if missing:
                raise ParamsError(f"suites.{name}.episodes: no budget for profile {quote(missing[0])}; give one per "
                                  f"profile ({', '.join(self.profiles)})")
        self.envs = {**_default_envs(), **{name: _task_settings(name, value) for name, value in self.envs.items()}}
        self.analysis.convergence_bar = {name: suite.convergence_bar for name, suite in self.suites.items()}
        self.analysis.suite_titles = {name: suite.title for name, suite in self.suites.items() if suite.title}
        self.analysis.substitutes = {}
        for exp in self.experiments:
            if exp.substitute_for:
                self.analysis.substitutes.setdefault(exp.suite, {})[exp.name] = exp.substitute_for
        self._suite_tasks: dict[str, str] = {}
        seen: set[tuple[str, str]] = set()
        for k, exp in enumerate(self.experiments):
            where = f"experiments[{k}]"
            if exp.task not in tasks.TASKS:
                raise ParamsError(f"{where}.task: {quote(exp.task)} is not a registered task ({', '.join(tasks.TASKS)}); "
                                  "register it in avlib.envs.tasks")
            if exp.suite not in self.suites:
                raise ParamsError(f"{where}.suite: {quote(exp.suite)} is not defined in suites "
                                  f"({', '.join(self.suites)}); add it there")
            other = self._suite_tasks.setdefault(exp.suite, exp.task)
            if other != exp.task:
                raise ParamsError(f"{where}.suite: {quote(exp.suite)} already has runs on task {other!r}; a suite is "
                                  f"one task, so give the {exp.task} runs a suite of their own")
            if (exp.suite, exp.name) in seen:
                raise ParamsError(f"{where}: configuration {quote(exp.name)} is listed twice in suite {quote(exp.suite)}")
            seen.add((exp.suite, exp.name))
        for name, compared in self.analysis.comparisons.items():
            self._check_comparison(name, compared)
        # every suite's overrides are checked when the file is read; the analysis learns what its rows log
        self.analysis.row_logs = {name: self.for_suite(name).protocol.rows for name in self._suite_tasks}

    def for_suite(self, suite: str) -> Params:
        """The parameters ``suite``'s runs and baselines read: these, with the suite's overrides merged into its task's
        ``envs`` entry, ``algos``, ``models`` and ``protocol`` (``params.yaml: suites.<suite>.overrides``).

        Built on each call from the current top-level values, so a setting changed after loading (``--precision``)
        reaches every suite."""
        task = self.task_of(suite)  # a clear error for a suite without experiments
        over, where = self.suites[suite].overrides, f"suites.{suite}.overrides"
        view = copy.copy(self)
        if over.env:
            view.envs = {**self.envs, task: _task_settings(task, merged(to_data(self.envs[task]), over.env),
                                                           f"{where}.env")}
        if over.algos:
            view.algos = from_data(AlgosConfig, merged(to_data(self.algos), over.algos), f"{where}.algos")
        if over.models:
            view.models = from_data(ModelsConfig, merged(to_data(self.models), over.models), f"{where}.models")
            _check_clip_grad(view.models, f"{where}.models")
        if over.protocol:
            view.protocol = from_data(Protocol, merged(to_data(self.protocol), over.protocol), f"{where}.protocol")
        return view

    def _check_comparison(self, name: str, compared: list[str]) -> None:
        """Refuse a comparison whose suites' scores are not on one scale (:attr:`AnalysisConfig.comparisons`)."""
        where = f"analysis.comparisons.{name}"
        if name in self.suites:
            raise ParamsError(f"{where}: {quote(name)} is also a suite's name; give the comparison another name")
        for suite in compared:
            if suite not in self.suites:
                raise ParamsError(f"{where}: {quote(suite)} is not defined in suites ({', '.join(self.suites)})")
            if suite not in self._suite_tasks:
                raise ParamsError(f"{where}: suite {quote(suite)} has no experiments; list its configurations "
                                  "under experiments.<task> or drop it from the comparison")
        first, *rest = compared
        reference = self.suites[first]
        for suite in rest:
            other = self.suites[suite]
            budgets = [p for p in self.profiles if 0 not in (reference.episodes[p], other.episodes[p])
                       and reference.episodes[p] != other.episodes[p]]
            differs = ("its task" if self.task_of(suite) != self.task_of(first) else
                       "its overrides" if other.overrides != reference.overrides else
                       "its convergence_bar" if other.convergence_bar != reference.convergence_bar else
                       f"its {budgets[0]} budget" if budgets else None)
            if differs:
                raise ParamsError(f"{where}: suite {quote(suite)} differs from {quote(first)} in {differs}, so their "
                                  "scores are not comparable; compare suites of one task, overrides, budget and bar")
        names = [exp.name for suite in compared for exp in self.suite_experiments(suite)]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ParamsError(f"{where}: configuration {quote(twice[0])} is in more than one of its suites; a "
                              "comparison tells its configurations apart by name")

    @property
    def budget(self) -> Profile:
        """The active profile."""
        return self.profiles[self.profile]

    def seed_of_run(self, suite: str, trial: int) -> int | None:
        """The seed of ``suite``'s trial slot ``trial`` under the active profile, or ``None`` if the profile leaves
        the slot unused (fewer seeds than slots, or no episodes for the suite)."""
        return self.seed_of_trial(trial) if self.episodes(suite) > 0 else None

    def seed_of_trial(self, trial: int) -> int | None:
        """The seed the active profile gives trial slot ``trial``, or ``None`` if the profile runs fewer trials."""
        seeds = self.budget.seeds
        return seeds[trial] if 0 <= trial < len(seeds) else None

    def episodes(self, suite: str) -> int:
        """Training episodes per run of ``suite`` under the active profile."""
        if suite not in self.suites:
            raise ParamsError(f"suites: {quote(suite)} is not defined; choose one of {', '.join(self.suites)}")
        return self.suites[suite].episodes[self.profile]

    def task_of(self, suite: str) -> str:
        """The ``envs`` entry ``suite``'s runs train on (the ``experiments`` list that names it)."""
        if suite not in self._suite_tasks:
            listed = ", ".join(self._suite_tasks) or "none"
            raise ParamsError(f"suites: {quote(suite)} has no experiments (suites with runs: {listed}); list its "
                              "configurations under experiments.<task>")
        return self._suite_tasks[suite]

    def suite_env_id(self, suite: str) -> str:
        """The Gymnasium id of ``suite``'s runs."""
        return self.for_suite(suite).envs[self.task_of(suite)].id

    def assumed_steps(self, suite: str) -> int:
        """Steps per episode the estimates assume for ``suite`` before any of its runs is timed: its task's."""
        return tasks.get(self.task_of(suite)).assumed_steps

    def suite_experiments(self, suite: str) -> list[Experiment]:
        """The configurations of ``suite``, in ``params.yaml`` order."""
        return [exp for exp in self.all_experiments() if exp.suite == suite]

    def all_experiments(self) -> list[Experiment]:
        """Every configuration of every suite."""
        return list(self.experiments)

    def experiment(self, suite: str, name: str) -> Experiment:
        """The configuration ``name`` (e.g. ``"ppo-cnn"``) of ``suite``; a clear error if it is not defined."""
        table = {exp.name: exp for exp in self.suite_experiments(suite)}
        if name not in table:
            raise ParamsError(f"suite {suite}: configuration {quote(name)} is not defined; choose one of "
                              f"{', '.join(table) or 'none'}")
        return table[name]


def _check_clip_grad(models: ModelsConfig, where: str) -> None:
    unknown = [name for name in models.clip_grad if name not in NETWORKS]
    if unknown:
        raise ParamsError(f"{where}.clip_grad: {quote(unknown[0])} is not a registered network; choose from "
                          f"{', '.join(NETWORKS)}")


def _task_settings(name: str, value: Any, where: str | None = None) -> Any:
    """``envs.<name>`` (or the data at ``where``) as its task's settings class (plain data is validated here)."""
    where = where or f"envs.{name}"
    if name not in tasks.TASKS:
        raise ParamsError(f"{where}: not a registered task ({', '.join(tasks.TASKS)}); register it in "
                          "avlib.envs.tasks or remove the entry")
    task = tasks.get(name)
    settings = value if isinstance(value, task.settings) else from_data(task.settings, value, where)
    if settings.id not in task.environments:
        raise ParamsError(f"{where}.id: {quote(settings.id)} is not allowed; choose one of "
                          f"{', '.join(task.environments)}")
    return settings


DERIVED = (("analysis", "convergence_bar"), ("analysis", "suite_titles"), ("analysis", "substitutes"),
           ("analysis", "row_logs"))
"""The schema keys a params file never holds: the analysis takes each suite's bar and title from ``suites``, the
substitutes from ``experiments`` and what each suite's rows log from its ``protocol.rows``."""
DERIVED_FROM = {"substitutes": "set substitute_for on the configuration's entry in experiments",
                "row_logs": "set protocol.rows (or suites.<suite>.overrides.protocol.rows)"}
"""Where a params file sets what a :data:`DERIVED` key holds (other keys: in ``suites.<suite>``)."""


def parse(data: object, source: str = "params.yaml") -> Params:
    """Validate plain data (a parsed YAML document) into :class:`Params`; errors name ``source``."""
    for section, key in DERIVED:
        if isinstance(data, dict) and isinstance(data.get(section), dict) and key in data[section]:
            where = DERIVED_FROM.get(key, "set each suite's value in suites.<suite>")
            raise ParamsError(f"{source}: {section}.{key}: {where} instead")
    try:
        return from_data(Params, data)
    except ParamsError as exc:
        raise ParamsError(f"{source}: {exc}") from None


def load(path: str | Path | None = None, profile: str | None = None) -> Params:
    """Load and validate a parameter file.

    Args:
        path: the YAML file; default ``params.yaml`` at the repository root.
        profile: override the file's ``profile`` key.

    Raises:
        ParamsError: one line naming the file, the key path, the bad value and what is allowed.
    """
    path = Path(path) if path is not None else paths.PARAMS
    source = str(path.name if path == paths.PARAMS else path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or "not UTF-8 text"
        raise ParamsError(f"{path}: cannot be read ({reason}); pass an existing params file") from None
    data = read_yaml(text, source)
    if profile is not None:
        data = dict(data if isinstance(data, dict) else {}, profile=profile)
    return parse(data, source)


DELIBERATE = "code default"
"""The comment words that mark a ``params.yaml`` value deliberately different from the schema default."""


def undocumented_differences(text: str) -> list[str]:
    """Key paths where a parameter file's value differs from the schema default without saying so.

    ``params.yaml`` and the dataclass defaults are one source of defaults: a value may differ only deliberately,
    with a comment on its line (or the line of its block) containing :data:`DELIBERATE`, e.g.
    ``init_sigma: 0.05  # differs from the code default 0.03: ...``. Keys the file leaves out are not compared.
    """
    lines = text.splitlines()
    root = compose_yaml(text, "params file")
    found: list[str] = []

    def walk(node: yaml.Node, default: object, path: tuple[str, ...]) -> None:
        if default in ({}, []):
            return  # data with no code default (suites, experiments): nothing to differ from
        if isinstance(node, yaml.MappingNode) and isinstance(default, dict):
            for key_node, value_node in node.value:
                key = key_node.value
                if key in default:
                    walk(value_node, default[key], (*path, key))
            return
        value = read_yaml(yaml.serialize(node), "params file")
        if value != default:
            line = lines[node.start_mark.line] if node.start_mark.line < len(lines) else ""
            if DELIBERATE not in line.partition("#")[2]:
                found.append(".".join(path))

    if root is not None:
        walk(root, to_data(Params()), ())
    return found


def dump(params: Params) -> str:
    """The YAML text of ``params`` (round-trips through :func:`parse`)."""
    data = to_data(params)
    for section, key in DERIVED:
        data[section].pop(key, None)
    for suite in data["suites"].values():  # a section a suite does not override is left out, as in params.yaml
        suite["overrides"] = {section: value for section, value in suite["overrides"].items() if value}
    return yaml.safe_dump(data, sort_keys=False)
