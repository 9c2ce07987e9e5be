"""The experiment configuration: ``params.yaml`` mirrored by typed dataclasses.

Every experiment parameter lives in ``params.yaml`` (pure data, DVC tracks it); this module is its schema.
:func:`load` validates a file and returns :class:`Params`; a protocol *profile* (``paper``, ``quick``,
``smoke``) selects episode budgets and seeds without editing any other key.

Example:
    >>> from avlib import config
    >>> params = config.load()                      # paths.ROOT / "params.yaml"
    >>> params.budget.episodes("vista"), params.budget.seeds
    (250, [0, 1, 2, 3])
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

from avlib import paths
from avlib.algos.config import AlgosConfig
from avlib.analysis.config import AnalysisConfig
from avlib.envs.racecar.config import RacecarEnvConfig
from avlib.envs.vista.config import OvertakeConfig, TracesConfig, VistaEnvConfig
from avlib.models.config import ModelsConfig
from avlib.schema import ParamsError, bounded, compose_yaml, from_data, quote, read_yaml, to_data


@dataclass
class Profile:
    """Episode budget and seeds of one protocol profile."""

    vista_episodes: int = bounded(250, 1, 100000, doc="training episodes per VISTA run")
    racecar_episodes: int = bounded(500, 1, 100000, doc="training episodes per Racecar run")
    vista_well_posed_episodes: int = bounded(100, 1, 100000, doc="training episodes per run of the well-posed VISTA "
                                             "reward (beyond the paper; a smaller budget beside Table 1's)")
    seeds: list[int] = bounded([0, 1, 2, 3], 0, 2**31 - 1, doc="seeds (trials) per configuration")
    trace_seconds: float = bounded(60.0, 1.0, 3600.0, doc="length of each recorded trace in s")
    max_episode_steps: int | None = bounded(None, 1, 1_000_000, doc="cap on every env's time limit (null: the env's own)")

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ParamsError("seeds: [] must list at least one seed")
        if len(set(self.seeds)) != len(self.seeds):
            raise ParamsError(f"seeds: {quote(self.seeds)} lists a seed twice")

    def episodes(self, suite: str) -> int:
        """Training episodes per run of ``suite`` (a key of :data:`SUITES`)."""
        if not hasattr(self, f"{suite}_episodes"):
            raise ParamsError(f"profiles: no episode budget for {quote(suite)} runs; give the episodes explicitly")
        return getattr(self, f"{suite}_episodes")


def _default_profiles() -> dict[str, Profile]:
    return {
        "paper": Profile(),
        "quick": Profile(vista_episodes=6, racecar_episodes=3, vista_well_posed_episodes=6, seeds=[0, 1],
                         trace_seconds=20.0, max_episode_steps=100),
        "smoke": Profile(vista_episodes=2, racecar_episodes=2, vista_well_posed_episodes=2, seeds=[0, 1],
                         trace_seconds=10.0, max_episode_steps=60),
    }


@dataclass(frozen=True)
class Suite:
    """A set of runs analysed together: the simulator whose ``params.envs`` entry it uses, and task overrides."""

    envs: Literal["vista", "racecar"]
    """Which ``params.envs`` entry (and environment id) the suite's runs use."""
    overrides: dict[str, Any] = field(default_factory=dict)
    """Task settings merged over ``params.envs.<envs>`` for this suite's runs."""


SUITES: dict[str, Suite] = {
    "vista": Suite("vista"),
    "vista_well_posed": Suite("vista", {"reward": "well_posed"}),
    "racecar": Suite("racecar"),
}
"""The suites: runs go to ``data/runs/<suite>``, configurations to ``experiments.<suite>``, budgets to
``profiles.*.<suite>_episodes``, baselines to ``data/baselines/<suite>.csv``. ``vista_well_posed`` is the obstacle
task under the well-posed reward (README, "Readings of the paper"): beyond the paper, so never in Table 1's rows."""


@dataclass
class Experiment:
    """One configuration of the protocol: an (algorithm, network) pair and its learning rate (Table 1)."""

    algo: Literal["reinforce", "a2c", "ppo", "sac", "td3", "ddpg"]
    model: Literal["cnn", "vit", "resnet50"]
    lr: float = bounded(5e-5, 0.0, 1.0, lo_open=True, doc="Adam learning rate")

    @property
    def name(self) -> str:
        """``<algo>-<model>``, the configuration's name in run folders and tables."""
        return f"{self.algo}-{self.model}"


def _table1(*rows: tuple[str, str, float]) -> list[Experiment]:
    return [Experiment(algo, model, lr) for algo, model, lr in rows]  # type: ignore[arg-type]


@dataclass
class Experiments:
    """The protocol's configurations per suite (paper: 5 on VISTA, 1 on Racecar).

    Lists of mappings, so DVC's ``matrix`` hands each stage its entry (``${item.exp.algo}``) and the stage can
    declare exactly the algorithm and model parameters it reads (``algos.${item.exp.algo}``).
    """

    vista: list[Experiment] = field(default_factory=lambda: _table1(
        ("reinforce", "cnn", 5e-5), ("a2c", "cnn", 5e-5), ("ppo", "cnn", 5e-5), ("a2c", "vit", 5e-6), ("ppo", "vit", 5e-6)))
    """VISTA configurations (paper Table 1)."""
    racecar: list[Experiment] = field(default_factory=lambda: _table1(("a2c", "resnet50", 5e-5)))
    """Racecar configurations (paper Figure 3)."""
    vista_well_posed: list[Experiment] = field(default_factory=lambda: _table1(
        ("reinforce", "cnn", 5e-5), ("a2c", "cnn", 5e-5), ("ppo", "cnn", 5e-5)))
    """The CNN configurations again under the well-posed reward (beyond the paper)."""

    def __post_init__(self) -> None:
        for suite in SUITES:
            names = [exp.name for exp in getattr(self, suite)]
            twice = sorted({n for n in names if names.count(n) > 1})
            if twice:
                raise ParamsError(f"{suite}: configuration {quote(twice[0])} is listed twice")


@dataclass
class Envs:
    """Environment settings per suite."""

    vista: VistaEnvConfig = field(default_factory=VistaEnvConfig)
    racecar: RacecarEnvConfig = field(default_factory=RacecarEnvConfig)
    vista_overtake: OvertakeConfig = field(default_factory=OvertakeConfig)
    """Beyond the paper: the overtaking task (``avlib/VistaOvertake-v0``)."""


@dataclass
class Protocol:
    """Algorithm 1: train one episode, then evaluate the current policy for one episode."""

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
    envs: Envs = field(default_factory=Envs)
    models: ModelsConfig = field(default_factory=ModelsConfig)
    algos: AlgosConfig = field(default_factory=AlgosConfig)
    experiments: Experiments = field(default_factory=Experiments)
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    """Final-performance window, bootstrap settings and figure band of the analysis stage."""

    def __post_init__(self) -> None:
        if self.profile not in self.profiles:
            choices = quote(", ".join(self.profiles))[1:-1]
            raise ParamsError(f"profile: {quote(self.profile)} is not defined; choose one of {choices}")
        for name, prof in self.profiles.items():
            if len(prof.seeds) > len(self.protocol.trials):
                raise ParamsError(f"profiles.{name}.seeds: {quote(prof.seeds)} has more seeds than protocol.trials "
                                  f"({len(self.protocol.trials)} slots); add slots or drop seeds")
        names = [r.name for r in self.traces.recordings]
        if self.traces.hard_trace not in names:
            raise ParamsError(f"traces.hard_trace: {quote(self.traces.hard_trace)} is not one of the recordings "
                              f"{quote(names)}")

    @property
    def budget(self) -> Profile:
        """The active profile."""
        return self.profiles[self.profile]

    def seed_of_trial(self, trial: int) -> int | None:
        """The seed the active profile gives trial slot ``trial``, or ``None`` if the profile runs fewer trials."""
        seeds = self.budget.seeds
        return seeds[trial] if 0 <= trial < len(seeds) else None

    def experiment(self, suite: str, name: str) -> Experiment:
        """The configuration ``name`` (e.g. ``"ppo-cnn"``) of ``suite``; a clear error if it is not defined."""
        table = {exp.name: exp for exp in getattr(self.experiments, suite)}
        if name not in table:
            raise ParamsError(f"experiments.{suite}: {quote(name)} is not defined; choose one of {', '.join(table)}")
        return table[name]


def parse(data: object, source: str = "params.yaml") -> Params:
    """Validate plain data (a parsed YAML document) into :class:`Params`; errors name ``source``."""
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
    return yaml.safe_dump(to_data(params), sort_keys=False)
