"""``avlib bench learning``: does a faster implementation learn as well? avlib's protocol next to Stable-Baselines3.

Each (implementation, seed) run trains ``--episodes`` episodes and evaluates the mean action for one episode on a
fresh environment after each, with the protocol's evaluation seeds:

- ``avlib``: ``avlib train`` itself (Algorithm 1), at the chosen ``--precision``;
- ``sb3``: Stable-Baselines3's PPO/A2C/SAC/TD3 with avlib's encoder as its features extractor and the same
  hyperparameters (see :mod:`avlib.bench.train_speed`), float32, its own update schedule (every ``n_steps``),
  and a callback that runs the evaluation episode whenever the training environment finishes one.

Runs go to subprocesses, ``--jobs`` at a time, one torch thread each. The summary compares the mean evaluation
return of the last ``--last`` episodes per seed: an implementation "learns no worse" when its seed mean lies
within the other's seed spread (min..max) or above it. Results: ``<out>/learning_<algo>-<model>.csv`` (every
episode of every run) and ``.md`` (the summary).
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import shutil
import subprocess
import tempfile
import time
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from avlib import baselines, paths, seeding
from avlib import io as avio
from avlib.bench.common import add_params_arguments, bench_spec, child_command, optional_flags, params_flags
from avlib.bench.train_speed import sb3_model
from avlib.models.config import PRECISIONS

COLUMNS = ("impl", "precision", "seed", "episode", "train_return", "train_steps", "eval_return", "eval_steps",
           "eval_terminal", "env_steps", "wall_s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``avlib bench learning``."""

    parser.add_argument("--env", required=True, help="Gymnasium id, e.g. avlib/VistaLane-v0")
    parser.add_argument("--algo", required=True, choices=("ppo", "a2c", "sac", "td3", "ddpg"),
                        help="the algorithm (SB3's side: ppo, a2c, sac, td3)")
    parser.add_argument("--model", required=True, help="cnn, vit or resnet50")
    parser.add_argument("--episodes", type=int, default=60, help="training episodes per run")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--impl", nargs="+", default=["avlib", "sb3"], choices=("avlib", "sb3"))
    parser.add_argument("--precision", default=None, choices=PRECISIONS, help="avlib's models.precision")
    parser.add_argument("--sb3-steps", type=int, default=None, metavar="N",
                        help="train SB3 for N environment steps instead of --episodes episodes: SB3 updates only every "
                             "n_steps, so in the same number of short early episodes it sees far fewer steps than "
                             "avlib's protocol, which also updates at every episode end")
    parser.add_argument("--name", default=None, help="results file stem (default: <algo>-<model>)")
    parser.add_argument("--last", type=int, default=20, help="episodes at the end whose evaluation returns are compared")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time (one torch thread each)")
    parser.add_argument("--baselines", nargs="*", default=None, metavar="NAME",
                        help="also drive these baselines (zero, scripted, avoider; none given: zero and scripted) on "
                             "the evaluation seeds of each seed's last --last episodes, as rows beside the learners")
    parser.add_argument("--trace", action="append", default=None, metavar="DIR", help="VISTA trace folder (repeatable)")
    parser.add_argument("--env-kwargs", default=None, metavar="JSON", help="extra gymnasium.make arguments (JSON)")
    add_params_arguments(parser)
    parser.add_argument("--out", default=None, metavar="DIR", help="results folder (default: bench/learning/)")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)  # "impl:seed:file", a child run


def run(args: argparse.Namespace) -> int:
    """Train every (impl, seed) run, then write and print the comparison."""
    if args.one:
        impl, seed, path = args.one.split(":", 2)

        rows = (_run_avlib if impl == "avlib" else _run_sb3)(args, int(seed))
        avio.write_text(Path(path), json.dumps(rows))
        return 0

    bench_spec(args, args.seeds[0], args.episodes)  # bad settings: one line here, before any child starts
    out = Path(args.out) if args.out else paths.BENCH / "learning"
    name = args.name or f"{args.algo}-{args.model}"
    # Finished runs are kept here until the results are written, so an interrupted check reruns only the others.
    work = out / f".{name}.runs"
    work.mkdir(parents=True, exist_ok=True)
    jobs = [(impl, seed) for seed in args.seeds for impl in args.impl]
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        results = list(pool.map(lambda job: _child(args, *job, work), jobs))
    rows = [row for rs in results for row in rs]
    if args.baselines is not None:
        rows += baseline_rows(args, rows)
    summary = summarize(rows, args.last)
    _write(out, name, rows, summary, args)
    shutil.rmtree(work)
    for line in _summary_lines(summary, args):
        print(line)
    return 0


def _child(args: argparse.Namespace, impl: str, seed: int, work: Path) -> list[dict[str, Any]]:
    """One (impl, seed) run in its own process; a run finished earlier (its JSON in ``work``) is reused."""
    path = work / f"{impl}-{seed}-{args.episodes}.json"
    if path.is_file():
        return json.loads(path.read_text())
    cmd = [*child_command("avlib.bench.learning"), "--env", args.env, "--algo", args.algo, "--model", args.model,
           "--episodes", str(args.episodes), "--one", f"{impl}:{seed}:{path}",
           *params_flags(args), *optional_flags((("--precision", args.precision), ("--env-kwargs", args.env_kwargs),
                                                 ("--sb3-steps", args.sb3_steps)), args.trace)]
    subprocess.run(cmd, check=True)
    return json.loads(path.read_text())


def _spec(args: argparse.Namespace, seed: int):
    import torch

    torch.set_num_threads(1)
    return bench_spec(args, seed, args.episodes)


def _run_avlib(args: argparse.Namespace, seed: int) -> list[dict[str, Any]]:
    from avlib.train import train

    spec = _spec(args, seed)
    with tempfile.TemporaryDirectory() as tmp:
        with open(train(spec, Path(tmp) / "run", device="cpu", progress=False), newline="") as fh:
            rows = list(csv.DictReader(fh))
    return [{"impl": "avlib", "precision": spec.models.precision, "seed": seed, "episode": int(r["episode"]),
             "train_return": float(r["train_return"]), "train_steps": int(r["train_steps"]),
             "eval_return": float(r["eval_return"]), "eval_steps": int(float(r["eval_steps"])),
             "eval_terminal": r["eval_terminal"] or "time_limit", "env_steps": int(r["env_steps"]),
             "wall_s": float(r["wall_s"])} for r in rows]


def baseline_rows(args: argparse.Namespace, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each baseline on the evaluation seeds of the learners' last ``--last`` episodes, as rows of :data:`COLUMNS`."""
    from avlib.train.envs import env_factory

    names = args.baselines or list(baselines.BASELINES)
    spec = _spec(args, args.seeds[0])
    env = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)()
    out = []
    try:
        for name in names:
            policy = baselines.policy_for(name, spec.task)
            for seed in args.seeds:
                episodes = sorted({int(r["episode"]) for r in rows if int(r["seed"]) == seed})[-args.last:]
                for episode in episodes:
                    env_seed = seeding.eval_seed(seed, episode - 1, spec.protocol.eval_seed_offset)
                    result = baselines.drive_baseline(env, policy, env_seed)
                    out.append({"impl": f"baseline:{name}", "precision": "-", "seed": seed, "episode": episode,
                                "train_return": None, "train_steps": 0, "eval_return": result["return"],
                                "eval_steps": result["steps"], "eval_terminal": result["terminal"], "env_steps": 0,
                                "wall_s": 0.0})
    finally:
        env.close()
    return out


def _run_sb3(args: argparse.Namespace, seed: int) -> list[dict[str, Any]]:
    import gymnasium
    import numpy as np
    from stable_baselines3.common.callbacks import BaseCallback

    from avlib.train.envs import env_factory

    spec = _spec(args, seed)
    model, _ = sb3_model(spec, argparse.Namespace(device="cpu"))
    factory = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)
    protocol = spec.protocol
    rows: list[dict[str, Any]] = []
    start = time.perf_counter()

    def evaluate(episode: int) -> tuple[float, int, str]:
        env = factory()
        one = np.ones(env.action_space.shape, np.float32)
        env = gymnasium.wrappers.RescaleAction(env, -one, one)  # the scale SB3's policy acts in
        try:
            obs, _ = env.reset(seed=seeding.eval_seed(seed, episode, protocol.eval_seed_offset))
            total, steps, done = 0.0, 0, False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, info = env.step(action)
                total, steps, done = total + float(reward), steps + 1, terminated or truncated
            return total, steps, info.get("terminal") or "time_limit"
        finally:
            env.close()

    class EvaluateEachEpisode(BaseCallback):
        """After each finished training episode: one mean-action evaluation episode; stop after the budget."""

        def _on_step(self) -> bool:
            if not self.locals["dones"][0]:
                return True
            info = self.locals["infos"][0]["episode"]  # from SB3's Monitor wrapper
            eval_return, eval_steps, terminal = evaluate(len(rows))
            rows.append({"impl": "sb3", "precision": "fp32", "seed": seed, "episode": len(rows) + 1,
                         "train_return": float(info["r"]), "train_steps": int(info["l"]), "eval_return": eval_return,
                         "eval_steps": eval_steps, "eval_terminal": terminal, "env_steps": int(self.num_timesteps),
                         "wall_s": time.perf_counter() - start})
            return args.sb3_steps is not None or len(rows) < spec.episodes

    model.learn(total_timesteps=args.sb3_steps or 10**9, callback=EvaluateEachEpisode())
    model.get_env().close()
    return rows


def summarize(rows: list[dict[str, Any]], last: int) -> dict[str, dict[str, Any]]:
    """Per implementation: each seed's mean evaluation return over its last ``last`` episodes, their mean and spread.

    ``no_worse`` says whether this implementation's seed mean is at least the lowest seed mean of every other
    implementation (within their spread or above it).
    """
    import numpy as np

    by_impl: dict[str, dict[int, list[dict[str, Any]]]] = {}
    for r in rows:
        by_impl.setdefault(r["impl"], {}).setdefault(int(r["seed"]), []).append(r)
    out: dict[str, dict[str, Any]] = {}
    for impl, seeds in by_impl.items():
        tails = {s: sorted(rs, key=lambda r: r["episode"])[-last:] for s, rs in sorted(seeds.items())}
        finals = {s: float(np.mean([r["eval_return"] for r in tail])) for s, tail in tails.items()}
        causes = Counter(r.get("eval_terminal") or "time_limit" for tail in tails.values() for r in tail)
        total = sum(causes.values())
        values = list(finals.values())
        out[impl] = {"precision": next(iter(seeds.values()))[0]["precision"], "seeds": finals,
                     "terminal_shares": {c: n / total for c, n in sorted(causes.items())},
                     "mean": float(np.mean(values)), "min": min(values), "max": max(values),
                     "wall_s": {s: float(rs[-1]["wall_s"]) for s, rs in sorted(seeds.items())},
                     "env_steps": {s: int(rs[-1]["env_steps"]) for s, rs in sorted(seeds.items())}}
    learners = {impl: s for impl, s in out.items() if not impl.startswith("baseline:")}
    for impl, s in out.items():
        s["no_worse"] = all(s["mean"] >= o["min"] for other, o in learners.items() if other != impl)
    return out


def _summary_lines(summary: dict[str, dict[str, Any]], args: argparse.Namespace) -> list[str]:
    causes = sorted({c for s in summary.values() for c in s["terminal_shares"]})
    lines = [f"| impl | precision | mean eval return, last {args.last} episodes, per seed | seed mean | spread | "
             "no worse than the other learners | wall s per run, evaluation included | env steps per run | "
             + " | ".join(f"{c.replace('_', ' ')} share" for c in causes) + " |",
             "|---|---|---|---|---|---|---|---|" + "---|" * len(causes)]
    for impl, s in summary.items():
        per_seed = ", ".join(f"{seed}: {v:.1f}" for seed, v in s["seeds"].items())
        walls = ", ".join(f"{v:.0f}" for v in s["wall_s"].values())
        steps = ", ".join(str(v) for v in s["env_steps"].values())
        shares = " | ".join(f"{s['terminal_shares'].get(c, 0.0):.2f}" for c in causes)
        verdict = "-" if impl.startswith("baseline:") else ("yes" if s["no_worse"] else "no")
        lines.append(f"| {impl} | {s['precision']} | {per_seed} | {s['mean']:.1f} | {s['min']:.1f}..{s['max']:.1f} | "
                     f"{verdict} | {walls} | {steps} | {shares} |")
    return lines


def _write(out: Path, name: str, rows: list[dict[str, Any]], summary: dict[str, dict[str, Any]],
           args: argparse.Namespace) -> None:

    out.mkdir(parents=True, exist_ok=True)
    with avio.atomic_open(out / f"learning_{name}.csv", "w") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    traces = " ".join(f"--trace {t}" for t in args.trace or [])
    command = (f"avlib bench learning --env {args.env} --algo {args.algo} --model {args.model} --episodes {args.episodes} "
               f"--seeds {' '.join(map(str, args.seeds))} --impl {' '.join(args.impl)}"
               f"{' --precision ' + args.precision if args.precision else ''}"
               f"{''.join(' --set ' + shlex.quote(item) for item in args.overrides or [])}"
               f"{' --sb3-steps ' + str(args.sb3_steps) if args.sb3_steps else ''}"
               f"{' --env-kwargs ' + shlex.quote(args.env_kwargs) if args.env_kwargs else ''}"
               f"{' --baselines ' + ' '.join(args.baselines) if args.baselines is not None else ''}"
               f"{' --last ' + str(args.last) if args.last != 20 else ''} {traces}").strip()
    text = [f"# Learning check: {args.algo}-{args.model} on {args.env}", "", f"`{command}`", "",
            "Each run evaluates the mean action for one episode on a fresh environment after every training episode; "
            f"the table compares the mean evaluation return of the last {args.last} episodes. Budget: "
            + (f"{args.episodes} training episodes for avlib, {args.sb3_steps} environment steps for SB3."
               if args.sb3_steps else f"{args.episodes} training episodes each."), "",
            *_summary_lines(summary, args)]
    avio.write_text(out / f"learning_{name}.md", "\n".join(text) + "\n")
