"""``avlib bench ablation``: the gap between the authors' protocol and avlib's earlier reading, one factor at a time.

The settings (the authors' protocol, one factor switched back at a time, all of them) are
:mod:`avlib.bench.ablation_settings`'s, derived from ``params.yaml``. Every (algorithm, setting, seed) run trains
``--rows`` rows (``episodes.csv`` rows: what ``protocol.rows`` says a row is) in its own folder
``<out>/<algo>/<setting>/seed<k>/`` (``checkpoint.pt`` beside it, never committed; a complete run is skipped, a
partial one resumes; a run that diverged is a result, kept with the rows before it), ``--jobs`` at a time in child
processes with one torch thread each. After training, each run's final policy drives its mean action for
``--eval-episodes`` episodes in the authors' environment (the yardstick: one reward scale and one meaning of an
episode for every setting) and the zero action drives the same seeds in the setting's own environment
(``yardstick.json``). The results (:mod:`avlib.bench.ablation_summary`) go to ``--out`` (default ``bench/ablation``):
``ablation.csv``, ``ablation.md`` and ``ablation.png``. A run whose folder another process holds (a second
``avlib bench ablation`` on the same ``--out``) is left to that process, so two commands share the runs; the table is
written by the command that finds every run done.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from avlib import baselines, paths, seeding
from avlib import io as avio
from avlib.bench.ablation_settings import (
    ALGOS,
    AUTHORS,
    BASE_MODELS,
    FACTORS,
    NETWORK,
    PREVIOUS,
    Setting,
    base_models,
    check_factors,
    selected,
    setting_spec,
    settings,
)
from avlib.bench.ablation_summary import markdown, run_folder, summarize, write_results
from avlib.bench.common import add_params_arguments, child_command, load_params, optional_flags, params_flags
from avlib.config import Params
from avlib.rollout import load_policy
from avlib.train.envs import missing_traces
from avlib.train.lock import RunFolderBusy

BUSY = 75
"""A child's exit status when another process trains its run (EX_TEMPFAIL: rerun later)."""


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
    folders = [run_folder(args.out, *job) for job in todo]
    busy = [folder for folder, code in zip(folders, codes, strict=True) if code == BUSY]
    failed = [folder for folder, code in zip(folders, codes, strict=True) if code not in (0, BUSY)]
    if busy:
        print(f"avlib bench ablation: {len(busy)} run(s) left to the process training them "
              f"({', '.join(map(str, busy))}); rerun the command when they finish to write the table")
    if failed:
        print(f"avlib bench ablation: {len(failed)} run(s) failed ({', '.join(map(str, failed))}); the others are "
              "kept: fix the cause and rerun the command to train only what is missing")
        return 1
    if busy:
        return BUSY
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
    except RunFolderBusy as exc:  # another ablation process trains it: left to that one
        print(f"avlib bench ablation: {exc}")
        return BUSY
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
