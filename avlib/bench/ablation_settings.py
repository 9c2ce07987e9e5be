"""What ``avlib bench ablation`` varies: the authors' protocol and each setting one factor away from it.

The base, ``authors``, is the ``vista`` suite's settings (:meth:`~avlib.config.Params.for_suite`: the authors'
scripts, ``params.yaml: suites.vista.overrides``). Each other setting switches one factor back to the top-level value
(avlib's earlier reading, the ``vista_text`` suite) by dropping that factor's keys from the suite's overrides
(:func:`setting_params`), so the ablation follows ``params.yaml`` (:data:`FACTORS`):

- ``collision_denominator``, ``reward_floor``, ``fixed_start`` (``env.start_seed``), ``termination``
  (``env.rotation_limit`` and ``env.max_episode_steps`` together), ``head`` (``models.head``), ``logging``
  (``protocol.rows`` and ``protocol.test_episodes``), ``algorithm`` (``algos.<algo>``, and ``models.clip_grad``,
  which networks clip their gradients);
- ``network``: the other one of the authors' network and avlib's counterpart (:data:`AVLIB_NETWORKS`): from the
  default base, avlib's CNN (:data:`BASE_MODELS`), the authors' CNN; left out where that is a GPU job
  (:data:`GPU_JOBS`: PPO with the authors' CNN);
- ``previous``: every factor switched back (the ``vista_text`` suite's readings, avlib's network).
"""

from __future__ import annotations

import copy
import dataclasses

from avlib.config import Params, SuiteOverrides
from avlib.schema import ParamsError

AUTHORS_SUITE = "vista"
"""The suite whose overrides are the authors' protocol: the ablation's base."""
PREVIOUS_SUITE = "vista_text"
"""The suite of avlib's earlier reading (the top-level settings): every factor switched back."""
AUTHORS = "authors"
PREVIOUS = "previous"
NETWORK = "network"


@dataclasses.dataclass(frozen=True)
class Factor:
    """One difference between the two protocols: the keys of ``suites.vista.overrides`` it drops (``section.key``;
    ``{algo}`` stands for the algorithm of the run)."""

    name: str
    title: str
    keys: tuple[str, ...]

    def paths(self, algo: str) -> tuple[str, ...]:
        """The override keys this factor drops for a run of ``algo``."""
        return tuple(key.format(algo=algo) for key in self.keys)


FACTORS = (
    Factor("collision_denominator", "collision denominator: the car's area", ("env.collision_denominator",)),
    Factor("reward_floor", "no reward floor", ("env.reward_floor",)),
    Factor("fixed_start", "a new start each episode", ("env.start_seed",)),
    Factor("termination", "steering-wheel limit and the 1000-step cap", ("env.rotation_limit", "env.max_episode_steps")),
    Factor("head", "avlib's head (softplus sigma from init_sigma)", ("models.head",)),
    Factor("logging", "rows: one mean-action evaluation per training episode", ("protocol.rows",
                                                                                 "protocol.test_episodes")),
    Factor("algorithm", "the algorithm's top-level settings", ("algos.{algo}", "models.clip_grad")),
)
"""The factors switched back one at a time, in the table's order."""
AVLIB_NETWORKS = {"cnn_authors": "cnn", "vit_authors": "vit"}
"""The authors' networks and avlib's counterpart of each (the ``network`` factor)."""
AUTHORS_NETWORKS = {avlib: authors for authors, avlib in AVLIB_NETWORKS.items()}
"""avlib's networks and the authors' network each stands in for."""
BASE_MODELS = {"ppo": "cnn", "a2c": "cnn", "reinforce": "cnn"}
"""The base network per algorithm (``--base-model``): avlib's CNN, on which a run of 100 rows takes minutes (A2C) to
tens of minutes (PPO) of one CPU core, where the authors' CNN (~2.3 GFLOPs a forward pass, ~23x avlib's) makes every
setting a job of hours; the ``network`` setting trains the authors' CNN instead."""
GPU_JOBS = {("ppo", "cnn_authors"): "PPO with the authors' CNN is a GPU job (one 20-step chunk of 10 epochs takes "
                                    "about a minute of convolutions on a CPU core)",
            ("ppo", "vit_authors"): "PPO with the authors' AC-ViT is a GPU job",
            ("a2c", "vit_authors"): "A2C with the authors' AC-ViT is a GPU job"}
"""(algorithm, network) pairs the ablation leaves out on a CPU, and why."""
ALGOS = tuple(BASE_MODELS)


@dataclasses.dataclass(frozen=True)
class Setting:
    """One run configuration of the ablation: the override keys it drops and the network it trains."""

    name: str
    title: str
    dropped: tuple[str, ...]
    model: str
    note: str = ""
    """Why the setting is left out (it then trains nothing)."""


def base_models(items: list[str] | None) -> dict[str, str]:
    """:data:`BASE_MODELS` with each ``ALGO=MODEL`` of ``--base-model`` applied."""
    out = dict(BASE_MODELS)
    for item in items or []:
        algo, sep, model = item.partition("=")
        if not sep or algo not in BASE_MODELS or not model:
            raise ValueError(f"--base-model {item!r}: write ALGO=MODEL with ALGO one of {', '.join(BASE_MODELS)}, "
                             "e.g. ppo=cnn_authors")
        out[algo] = model
    return out


def settings(algo: str, base: str) -> list[Setting]:
    """The ablation's settings for ``algo`` with the base network ``base``, in the table's order."""
    avlib_net = AVLIB_NETWORKS.get(base, base)
    every = tuple(key for factor in FACTORS for key in factor.paths(algo))
    network = network_setting(algo, base)
    return [Setting(AUTHORS, "none: the authors' protocol", (), base),
            *(Setting(f.name, f.title, f.paths(algo), base) for f in FACTORS), network,
            Setting(PREVIOUS, f"every factor (the {PREVIOUS_SUITE} suite's readings, {avlib_net})", every, avlib_net)]


def network_setting(algo: str, base: str) -> Setting:
    """The ``network`` setting: ``base`` swapped for its counterpart among the authors' and avlib's networks, or left
    out (with a note) where there is none or the pair is a GPU job."""
    if base in AVLIB_NETWORKS:
        other, title = AVLIB_NETWORKS[base], f"avlib's network ({AVLIB_NETWORKS[base]})"
    elif base in AUTHORS_NETWORKS:
        other, title = AUTHORS_NETWORKS[base], f"the authors' network ({AUTHORS_NETWORKS[base]})"
    else:
        return Setting(NETWORK, "the other network", (), base,
                       note=f"left out: {base} is neither one of the authors' networks nor avlib's counterpart of one")
    if (algo, other) in GPU_JOBS:
        return Setting(NETWORK, title, (), other, note=f"left out: {GPU_JOBS[(algo, other)]}")
    return Setting(NETWORK, title, (), other)


def selected(algo: str, base: str, names: list[str] | None) -> list[Setting]:
    """The settings of ``algo`` named in ``--settings`` (all for None); an unknown name is a clear error."""
    every = settings(algo, base)
    known = [s.name for s in every]
    unknown = [n for n in names or [] if n not in known]
    if unknown:
        raise ValueError(f"--settings {unknown[0]!r} is not a setting; choose from {', '.join(known)}")
    return [s for s in every if names is None or s.name in names]


def override_keys(params: Params) -> list[str]:
    """Every ``section.key`` of ``suites.vista.overrides`` (the authors' protocol's differences)."""
    over = params.suites[AUTHORS_SUITE].overrides
    return [f"{f.name}.{key}" for f in dataclasses.fields(SuiteOverrides) for key in getattr(over, f.name)]


def check_factors(params: Params, algos: list[str]) -> None:
    """Refuse an ablation that no longer matches ``params.yaml``: a factor key the authors' overrides do not hold (the
    factor would change nothing), or an override no factor switches back (``previous`` would keep it).

    Raises:
        ParamsError: one line naming the key and what to change.
    """
    where = f"params.yaml: suites.{AUTHORS_SUITE}.overrides"
    held = override_keys(params)
    for algo in algos:
        for factor in FACTORS:
            for key in factor.paths(algo):
                if key not in held:
                    raise ParamsError(f"{where} has no {key}, which the ablation's factor {factor.name!r} switches "
                                      "back; update avlib.bench.ablation_settings.FACTORS")
    patterns = {key for factor in FACTORS for key in factor.keys}
    for key in held:
        section, _, name = key.partition(".")
        if key not in patterns and not (section == "algos" and "algos.{algo}" in patterns):
            raise ParamsError(f"{where}.{key}: no factor of the ablation switches it back; add it to "
                              "avlib.bench.ablation_settings.FACTORS")


def setting_params(params: Params, dropped: tuple[str, ...]) -> Params:
    """The parameters of a setting: the ``vista`` suite's, with the override keys ``dropped`` back at their top-level
    values (the suite's own merge, :meth:`~avlib.config.Params.for_suite`, on a copy of its overrides)."""
    suite = params.suites[AUTHORS_SUITE]
    sections = {f.name: dict(getattr(suite.overrides, f.name)) for f in dataclasses.fields(SuiteOverrides)}
    for key in dropped:
        section, _, name = key.partition(".")
        sections[section].pop(name, None)
    view = copy.copy(params)
    view.suites = {**params.suites, AUTHORS_SUITE: dataclasses.replace(suite, overrides=SuiteOverrides(**sections))}
    return view.for_suite(AUTHORS_SUITE)


def learning_rate(params: Params, algo: str, base: str) -> float:
    """The learning rate of every setting of ``algo``: the ``vista`` suite's for (algo, base network), else the
    ``experiments`` list's for the pair (:func:`avlib.train.spec.experiment_lr`)."""
    from avlib.train.spec import experiment_lr

    return experiment_lr(params, params.task_of(AUTHORS_SUITE), algo, base, suite=AUTHORS_SUITE)


def setting_spec(params: Params, algo: str, base: str, setting: Setting, seed: int, rows: int,
                 traces: list[str] | None):
    """The :class:`~avlib.train.RunSpec` of one run of the ablation."""
    from avlib.train import run_spec

    task = params.task_of(AUTHORS_SUITE)
    view = setting_params(params, setting.dropped)
    return run_spec(view, view.envs[task].id, algo, setting.model, seed, episodes=rows, traces=traces,
                    lr=learning_rate(params, algo, base), task=task)
