"""``avlib bench ablation``: the gap between the authors' protocol and avlib's earlier reading, one factor at a time.

The base setting, ``authors``, is the ``vista`` suite's settings (:meth:`~avlib.config.Params.for_suite`: the
authors' scripts, ``params.yaml: suites.vista.overrides``). Each other setting switches one factor back to the
top-level value (avlib's earlier reading, the ``vista_text`` suite) by dropping that factor's keys from the suite's
overrides, so the ablation follows ``params.yaml`` (:data:`FACTORS`):

- ``collision_denominator``, ``reward_floor``, ``fixed_start`` (``env.start_seed``), ``termination``
  (``env.rotation_limit`` and ``env.max_episode_steps`` together), ``head`` (``models.head``), ``logging``
  (``protocol.rows`` and ``protocol.test_episodes``), ``algorithm`` (``algos.<algo>``, and ``models.clip_grad``,
  which networks clip their gradients);
- ``network``: the authors' network (``cnn_authors``) against avlib's (``cnn``); left out where the base network
  of the algorithm is already avlib's (``--base-model``: PPO's, as the authors' CNN is a GPU job for PPO);
- ``previous``: every factor switched back (the ``vista_text`` suite's readings, avlib's network).

Every (algorithm, setting, seed) run trains ``--rows`` rows (``episodes.csv`` rows: what ``protocol.rows`` says a row
is) in its own folder ``<out>/<algo>/<setting>/seed<k>/`` (``checkpoint.pt`` beside it, never committed; a complete
run is skipped, a partial one resumes; a run that diverged is a result, kept with the rows before it), ``--jobs`` at
a time in child processes with one torch thread each. After training, each run's final policy drives its mean action
for ``--eval-episodes`` episodes in the authors' environment (the yardstick: one reward scale and one meaning of an
episode for every setting) and the zero action drives the same seeds in the setting's own environment
(``yardstick.json``).

Results in ``--out`` (default ``bench/ablation``): ``ablation.csv`` (one row per algorithm and setting, :data:`COLUMNS`),
``ablation.md`` (the table and the command) and ``ablation.png``/``.pdf`` (per algorithm, each setting's curve of the
seed mean, as a trailing rolling mean over :data:`ROLLING_ROWS` rows).
"""

from __future__ import annotations

import argparse
import copy
import csv
import dataclasses
import json
import shlex
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from avlib import baselines, paths, seeding
from avlib import io as avio
from avlib.bench.common import add_params_arguments, child_command, load_params, optional_flags, params_flags
from avlib.config import Params, SuiteOverrides
from avlib.rollout import load_policy
from avlib.schema import ParamsError
from avlib.train.envs import missing_traces
from avlib.train.records import csv_text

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
BASE_MODELS = {"ppo": "cnn", "a2c": "cnn_authors", "reinforce": "cnn_authors"}
"""The base network per algorithm (``--base-model``): PPO with the authors' CNN is a GPU job (one 20-step chunk of 10
epochs takes about a minute of convolutions on a CPU core), so its base is avlib's CNN and its network factor is
left out."""
ALGOS = tuple(BASE_MODELS)
ROLLING_ROWS = 10
"""The figure's rolling window, the authors' (their figures' 10-row trailing mean)."""
FIRST_ROWS, LAST_ROWS = 10, 20
COLUMNS = ("algo", "setting", "switched_back", "model", "seeds", "rows", "pearson_r", "pearson_p", "first10_mean",
           "last20_mean", "zero_return", "yardstick_return", "yardstick_crash_share", "yardstick_steps",
           "yardstick_zero_return", "s_per_row", "note")
"""``ablation.csv``: per algorithm and setting, the seeds and rows analysed; Pearson r (and p) of row index vs the seed
mean (:func:`avlib.analysis.stats.pearson_trend`); the seed mean's mean over the first 10 and the last 20 rows; the
zero action's mean return in the setting's environment; the yardstick (the final policies' mean-action return, crash
share and length in the authors' environment, and the zero action's return there); training seconds per row."""


@dataclasses.dataclass(frozen=True)
class Setting:
    """One run configuration of the ablation: the override keys it drops and the network it trains."""

    name: str
    title: str
    dropped: tuple[str, ...]
    model: str
    note: str = ""
    """Why the setting is left out (it then trains nothing)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``avlib bench ablation``."""
    parser.add_argument("--algo", nargs="+", default=["ppo", "a2c"], choices=ALGOS, help="algorithms (default ppo a2c)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1], help="seeds per setting (default 0 1)")
    parser.add_argument("--rows", type=int, default=100, help="rows (episodes.csv rows) per run (default 100)")
    parser.add_argument("--settings", nargs="+", default=None, metavar="NAME",
                        help=f"only these settings (default all: {AUTHORS}, "
                             f"{', '.join(f.name for f in FACTORS)}, {NETWORK}, {PREVIOUS})")
    parser.add_argument("--base-model", action="append", default=None, metavar="ALGO=MODEL",
                        help="the base network of an algorithm (repeatable; default "
                             f"{' '.join(f'{a}={m}' for a, m in BASE_MODELS.items())})")
    parser.add_argument("--eval-episodes", type=int, default=5,
                        help="mean-action episodes of each final policy in the authors' environment (default 5)")
    parser.add_argument("--trace", action="append", default=None, metavar="DIR",
                        help="VISTA trace folder (repeatable; default the hard trace of params.yaml)")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (one torch thread each)")
    add_params_arguments(parser)
    parser.add_argument("--out", type=Path, default=paths.BENCH / "ablation",
                        help="results folder (default bench/ablation)")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)  # "algo:setting:seed", a child run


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
    network = (Setting(NETWORK, f"avlib's network ({avlib_net})", (), avlib_net) if base in AVLIB_NETWORKS else
               Setting(NETWORK, "avlib's network", (), base, note=f"left out: the base network {base} is already "
                       "avlib's (--base-model)"))
    return [Setting(AUTHORS, "none: the authors' protocol", (), base),
            *(Setting(f.name, f.title, f.paths(algo), base) for f in FACTORS), network,
            Setting(PREVIOUS, f"every factor (the {PREVIOUS_SUITE} suite's readings, {avlib_net})", every, avlib_net)]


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
                                      "back; update avlib.bench.ablation.FACTORS")
    patterns = {key for factor in FACTORS for key in factor.keys}
    for key in held:
        section, _, name = key.partition(".")
        if key not in patterns and not (section == "algos" and "algos.{algo}" in patterns):
            raise ParamsError(f"{where}.{key}: no factor of the ablation switches it back; add it to "
                              "avlib.bench.ablation.FACTORS")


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

    for exp in params.suite_experiments(AUTHORS_SUITE):
        if (exp.algo, exp.model) == (algo, base):
            return exp.lr
    return experiment_lr(params, params.task_of(AUTHORS_SUITE), algo, base)


def setting_spec(params: Params, algo: str, base: str, setting: Setting, seed: int, rows: int,
                 traces: list[str] | None):
    """The :class:`~avlib.train.RunSpec` of one run of the ablation."""
    from avlib.train import run_spec

    task = params.task_of(AUTHORS_SUITE)
    view = setting_params(params, setting.dropped)
    return run_spec(view, view.envs[task].id, algo, setting.model, seed, episodes=rows, traces=traces,
                    lr=learning_rate(params, algo, base), task=task)


def run_folder(out: Path, algo: str, setting: str, seed: int) -> Path:
    """Where one run of the ablation lives."""
    return Path(out) / algo / setting / f"seed{seed}"


def yardstick_seeds(seed: int, rows: int, offset: int, count: int) -> list[int]:
    """The reset seeds of the yardstick's episodes: the evaluation seeds of the row after the last
    (:func:`avlib.seeding.eval_seed`), so they are none of the seeds the run was evaluated on."""
    return [seeding.eval_seed(seed, rows, offset, k, count) for k in range(count)]


def is_done(folder: Path, rows: int, eval_episodes: int) -> bool:
    """Whether the run in ``folder`` has trained ``rows`` rows (or diverged before: a result too, which a rerun would
    only repeat) and its yardstick was driven at that budget."""
    meta, stick = folder / "run.json", folder / "yardstick.json"
    if not (meta.is_file() and stick.is_file()):
        return False
    try:
        state, done = json.loads(meta.read_text()), json.loads(stick.read_text())
    except (OSError, ValueError):  # damaged: the run resumes and rewrites both
        return False
    trained = (state.get("status") == "diverged" and "diverged" in done
               or state.get("status") == "complete" and state.get("episodes_done", 0) >= rows)
    return trained and done.get("rows") == rows and len(done.get("episodes", [])) == eval_episodes


def run(args: argparse.Namespace) -> int:
    """Train the missing runs, then write ``ablation.csv``, ``ablation.md`` and ``ablation.png`` into ``--out``."""
    params = load_params(args)
    models = base_models(args.base_model)
    for name, value, low in (("--rows", args.rows, 1), ("--eval-episodes", args.eval_episodes, 1), ("--jobs", args.jobs, 1)):
        if value < low:
            raise ValueError(f"{name} {value} must be at least {low}")
    if args.one:
        algo, setting, seed = args.one.split(":")
        return _run_one(args, params, algo, models[algo], setting, int(seed))
    check_factors(params, args.algo)
    jobs = []
    for algo in dict.fromkeys(args.algo):
        for setting in selected(algo, models[algo], args.settings):
            for seed in dict.fromkeys(args.seeds):
                if not setting.note:
                    spec = setting_spec(params, algo, models[algo], setting, seed, args.rows, args.trace)  # bad: here
                    missing = missing_traces(spec.env_kwargs)
                    if missing:
                        raise FileNotFoundError(f"--trace {missing[0]}: no such trace folder; record it (avlib traces "
                                                "synth) or pass another --trace")
                    jobs.append((algo, setting.name, seed))
    todo = [job for job in jobs if not is_done(run_folder(args.out, *job), args.rows, args.eval_episodes)]
    with ThreadPoolExecutor(args.jobs) as pool:
        codes = list(pool.map(lambda job: _child(args, *job), todo))
    failed = [run_folder(args.out, *job) for job, code in zip(todo, codes, strict=True) if code != 0]
    if failed:
        print(f"avlib bench ablation: {len(failed)} run(s) failed ({', '.join(map(str, failed))}); the others are "
              "kept: fix the cause and rerun the command to train only what is missing")
        return 1
    table = summarize(args, models)
    write_results(args, table)
    print(markdown(table))
    return 0


def _child(args: argparse.Namespace, algo: str, setting: str, seed: int) -> int:
    """One run in its own process (its exit status)."""
    flags = ["--rows", str(args.rows), "--eval-episodes", str(args.eval_episodes), "--out", str(args.out),
             *[part for item in args.base_model or [] for part in ("--base-model", item)], *params_flags(args),
             *optional_flags((), args.trace), "--one", f"{algo}:{setting}:{seed}"]
    return subprocess.run([*child_command("avlib.bench.ablation"), *flags], check=False).returncode


def _run_one(args: argparse.Namespace, params: Params, algo: str, base: str, name: str, seed: int) -> int:
    """Train (or resume) one run, then drive its yardstick; a refused run is one line naming its folder."""
    import torch

    from avlib.algos.base import TrainingDiverged  # torch
    from avlib.train import Trainer

    torch.set_num_threads(1)
    setting = next(s for s in settings(algo, base) if s.name == name)
    folder = run_folder(args.out, algo, name, seed)
    try:
        spec = setting_spec(params, algo, base, setting, seed, args.rows, args.trace)
        trainer = Trainer(spec, folder, device="cpu", resume=True)
        diverged = None
        try:
            trainer.run(progress="lines")
            policy = trainer.algo.policy
        except TrainingDiverged as exc:  # a result of its setting: the yardstick drives the last good policy
            diverged = str(exc)
            env, policy, _ = load_policy(folder)
            env.close()
        authors = setting_spec(params, algo, base, Setting(AUTHORS, "", (), setting.model), seed, args.rows, args.trace)
        result = yardstick(policy, spec, authors, args.eval_episodes)
        avio.write_json(folder / "yardstick.json", {**result, **({"diverged": diverged} if diverged else {})})
    except ValueError as exc:
        print(f"avlib bench ablation: {folder}: {exc}")
        return 1
    except KeyboardInterrupt as exc:  # Ctrl-C: the checkpoint holds the last row; a rerun resumes
        print(f"avlib bench ablation: {folder}: {exc or 'interrupted'}")
        return 130
    return 0


def yardstick(policy: Any, spec: Any, authors: Any, count: int) -> dict[str, Any]:
    """The final policy's mean action in the authors' environment (``authors``' spec) and the zero action in the
    run's own (``spec``'s) and in the authors', on the yardstick's seeds (:func:`yardstick_seeds`)."""
    import torch

    from avlib.train.envs import env_factory
    from avlib.train.evaluate import evaluate_episode

    seeds = yardstick_seeds(spec.seed, spec.episodes, authors.protocol.eval_seed_offset, count)
    authors_env = env_factory(authors.env_id, authors.env_kwargs, authors.max_episode_steps)
    own_env = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)
    episodes = [{"seed": s, **evaluate_episode(authors_env, policy, s, torch.device("cpu"))} for s in seeds]
    zero = baselines.policy_for("zero", spec.task)
    out: dict[str, Any] = {"rows": spec.episodes, "episodes": episodes}
    for key, factory in (("zero_own", own_env), ("zero_authors", authors_env)):
        env = factory()
        try:
            out[key] = [{"seed": s, **baselines.drive_baseline(env, zero, s)} for s in seeds]
        finally:
            env.close()
    return out


def _read_rows(folder: Path, rows: int) -> list[float]:
    with open(folder / "episodes.csv", newline="") as fh:
        return [float(r["eval_return"]) for r in csv.DictReader(fh)][:rows]


def _mean(values: list[float]) -> float:
    return sum(values) / len(values) if values else float("nan")


def summarize(args: argparse.Namespace, models: dict[str, str]) -> list[dict[str, Any]]:
    """One row of :data:`COLUMNS` per algorithm and setting (a left-out setting: its note, no numbers), with the seed
    mean curve under ``curve`` for the figure."""
    from avlib.analysis.stats import pearson_trend  # scipy

    table = []
    for algo in dict.fromkeys(args.algo):
        for setting in selected(algo, models[algo], args.settings):
            row: dict[str, Any] = {"algo": algo, "setting": setting.name, "switched_back": setting.title,
                                   "model": setting.model, "note": setting.note, "curve": []}
            if not setting.note:
                seeds = list(dict.fromkeys(args.seeds))
                folders = [run_folder(args.out, algo, setting.name, s) for s in seeds]
                curves = [_read_rows(f, args.rows) for f in folders]
                length = min(len(c) for c in curves)
                curve = [_mean([c[i] for c in curves]) for i in range(length)]
                sticks = [json.loads((f / "yardstick.json").read_text()) for f in folders]
                walls = [json.loads((f / "run.json").read_text())["timings"]["wall_s"] for f in folders]
                episodes = [e for s in sticks for e in s["episodes"]]
                r, p = pearson_trend(curve)
                diverged = [f"seed {s} diverged after {len(c)} row{'s' * (len(c) != 1)}"
                            for s, c, y in zip(seeds, curves, sticks, strict=True) if "diverged" in y]
                row.update(note="; ".join(diverged), seeds=" ".join(map(str, seeds)), rows=length, pearson_r=r,
                           pearson_p=p,
                           first10_mean=_mean(curve[:FIRST_ROWS]), last20_mean=_mean(curve[-LAST_ROWS:]),
                           zero_return=_mean([e["return"] for s in sticks for e in s["zero_own"]]),
                           yardstick_return=_mean([e["return"] for e in episodes]),
                           yardstick_crash_share=_mean([float(e["terminal"] == "crash") for e in episodes]),
                           yardstick_steps=_mean([float(e["steps"]) for e in episodes]),
                           yardstick_zero_return=_mean([e["return"] for s in sticks for e in s["zero_authors"]]),
                           s_per_row=_mean([w / max(len(c), 1) for w, c in zip(walls, curves, strict=True)]),
                           curve=curve)
            table.append(row)
    return table


def command(args: argparse.Namespace) -> str:
    """The ``avlib bench ablation`` command line that makes ``args``' results."""
    parts = ["avlib", "bench", "ablation", "--algo", *dict.fromkeys(args.algo), "--seeds", *map(str, args.seeds),
             "--rows", str(args.rows)]
    parts += ["--settings", *args.settings] if args.settings else []
    parts += [part for item in args.base_model or [] for part in ("--base-model", item)]
    parts += ["--eval-episodes", str(args.eval_episodes)] if args.eval_episodes != 5 else []
    parts += [] if Path(args.out).resolve() == (paths.BENCH / "ablation").resolve() else ["--out", str(args.out)]
    parts += params_flags(args) + optional_flags((), args.trace)
    return shlex.join(parts)


def _cell(value: Any, digits: int = 1) -> str:
    if value is None or value == "" or value != value:
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def markdown(table: list[dict[str, Any]]) -> str:
    """The table as Markdown."""
    head = ["algo", "setting", "switched back", "network", "seeds", "rows", "Pearson r (p)", "first 10 rows",
            "last 20 rows", "zero action", "yardstick: return", "crash share", "steps", "s per row", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table:
        if "pearson_r" not in r:  # left out
            cells = [r["algo"], r["setting"], r["switched_back"], r["model"]] + ["-"] * (len(head) - 5) + [r["note"]]
        else:
            cells = [r["algo"], r["setting"], r["switched_back"], r["model"], r["seeds"], str(r["rows"]),
                     f"{_cell(r['pearson_r'], 3)} ({_cell(r['pearson_p'], 3)})", _cell(r["first10_mean"]),
                     _cell(r["last20_mean"]), _cell(r["zero_return"]), _cell(r["yardstick_return"]),
                     _cell(r["yardstick_crash_share"], 2), _cell(r["yardstick_steps"], 0), _cell(r["s_per_row"]),
                     r["note"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_results(args: argparse.Namespace, table: list[dict[str, Any]]) -> list[Path]:
    """``ablation.csv``, ``ablation.md`` and the figure (``ablation.png`` and ``.pdf``) in ``--out``."""
    out = Path(args.out)
    avio.write_text(out / "ablation.csv", csv_text(table, COLUMNS))
    zero = {r["algo"]: r["yardstick_zero_return"] for r in table if r["setting"] == AUTHORS and "pearson_r" in r}
    text = [
        "# One factor at a time: from the authors' protocol back to avlib's earlier reading", "",
        f"`{command(args)}`", "",
        f"Base (`{AUTHORS}`): the `{AUTHORS_SUITE}` suite's settings (the authors' scripts, params.yaml "
        f"`suites.{AUTHORS_SUITE}.overrides`). Each setting switches one factor back to the top-level value (the "
        f"`{PREVIOUS_SUITE}` suite's); `{PREVIOUS}` switches every factor back. The learning rate is the base "
        "configuration's in every setting. A row is what the setting's `protocol.rows` makes it (authors: PPO the "
        "training episode's return under sampled actions, A2C an update of 10 vector steps and its sampled test "
        "episode; evaluation: one mean-action evaluation episode per training episode), so rows differ in meaning "
        "and in reward scale between settings; the yardstick compares them on one scale: each final policy's "
        "mean-action return in the authors' environment, over "
        f"{args.eval_episodes} episodes per seed (the zero action scores "
        + (", ".join(f"{algo}: {_cell(v)}" for algo, v in zero.items()) or "-") + " there). Pearson r: row index "
        "vs the seed mean; zero action: its mean return in the setting's own environment on the yardstick's seeds.",
        "", markdown(table)]
    avio.write_text(out / "ablation.md", "\n".join(text))
    return [out / "ablation.csv", out / "ablation.md", *draw(table, out / "ablation")]


def draw(table: list[dict[str, Any]], stem: Path) -> list[Path]:
    """Per algorithm, the trailing rolling mean (:data:`ROLLING_ROWS` rows) of each setting's seed mean curve."""
    from matplotlib.figure import Figure

    from avlib.analysis.trend import rolling_mean  # scipy
    from avlib.plots import save_figure  # pandas

    algos = list(dict.fromkeys(r["algo"] for r in table))
    fig = Figure(figsize=(6.5 * len(algos), 4.5), layout="constrained")
    for ax, algo in zip(fig.subplots(1, len(algos), squeeze=False)[0], algos, strict=True):
        for r in (r for r in table if r["algo"] == algo and r["curve"]):
            style = {"color": "black", "linewidth": 2.4} if r["setting"] in (AUTHORS, PREVIOUS) else {"linewidth": 1.2}
            if r["setting"] == PREVIOUS:
                style["linestyle"] = "--"
            ax.plot(range(1, len(r["curve"]) + 1), rolling_mean(r["curve"], ROLLING_ROWS), label=r["setting"], **style)
        ax.set(title=f"{algo}: one factor switched back", xlabel="row", ylabel="row return (seed mean)")
        ax.legend(fontsize=7)
    fig.suptitle(f"{ROLLING_ROWS}-row rolling mean; rows and reward scale differ between settings (see ablation.md)",
                 fontsize=9)
    return save_figure(fig, stem)
