"""``avlib bench train``: environment steps/s of training and peak memory, optionally against SB3.

``--impl avlib`` times avlib's collector and update (the protocol's evaluation episodes excluded, as SB3's
``learn`` has none); ``--impl sb3`` runs Stable-Baselines3's PPO/A2C/SAC/TD3 with the same encoder as its features
extractor, the same heads' width, the same hyperparameters and the same environment (off-policy: one encoder shared
by actor and critics, as avlib's, though SB3 trains it through the actor's loss and avlib through the critics').
``--impl both`` runs each in its own subprocess (so each peak RSS is its own), alternating ``--repeat`` times, and reports the
median. Results are upserted into ``bench/train_speed.csv`` and ``bench/train_speed.md``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from avlib import io as avio
from avlib import paths
from avlib.bench.common import add_params_arguments, bench_spec, child_command, optional_flags, params_flags
from avlib.estimate import fmt_rate
from avlib.models import create_policy
from avlib.models.config import PRECISIONS

SB3_ALGORITHMS = ("ppo", "a2c", "sac", "td3")
"""The algorithms with a Stable-Baselines3 counterpart configured like avlib's."""
FIELDS = ("env", "obs", "algo", "model", "impl", "precision", "schedule", "settings", "steps", "seconds", "steps_per_s",
          "cpu_s", "steps_per_cpu_s", "updates", "peak_rss_mb", "threads", "device", "repeats")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``avlib bench train``."""

    parser.add_argument("--env", required=True, help="Gymnasium id")
    parser.add_argument("--algo", required=True, help="reinforce, a2c, ppo (on-policy), sac, td3 or ddpg (off-policy)")
    parser.add_argument("--model", required=True, help="cnn, vit or resnet50")
    parser.add_argument("--steps", type=int, default=2048, help="environment steps to train for")
    parser.add_argument("--impl", default="avlib", choices=("avlib", "sb3", "both"), help="implementation(s) to time")
    parser.add_argument("--repeat", type=int, default=1, help="alternating repetitions with --impl both (median)")
    parser.add_argument("--schedule", default="steps", choices=("steps", "protocol"),
                        help="avlib's update schedule: every n_steps through episode ends (steps, as SB3's learn) or "
                             "also at every episode end (protocol, Algorithm 1)")
    parser.add_argument("--precision", default=None, choices=PRECISIONS,
                        help="avlib's models.precision (default: the params file's); SB3 always runs float32, as it has "
                             "no mixed-precision option")
    parser.add_argument("--seed", type=int, default=0)
    add_params_arguments(parser)
    parser.add_argument("--trace", action="append", default=None, metavar="DIR", help="VISTA trace folder (repeatable)")
    parser.add_argument("--env-kwargs", default=None, metavar="JSON", help="extra gymnasium.make arguments (JSON)")
    parser.add_argument("--device", default="cpu", choices=("auto", "cpu", "cuda"))
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--out", default=None, metavar="DIR", help="results folder (default: bench/)")
    parser.add_argument("--result-json", default=None, help=argparse.SUPPRESS)  # one measurement, for --impl both


def run(args: argparse.Namespace) -> int:
    """Measure, print, and record the results."""
    if args.impl == "both":
        bench_spec(args, args.seed, episodes=1)  # bad settings: one line here, before any child starts
        results = _side_by_side(args)
    else:
        results = [_measure(args, args.impl)]
        if args.result_json:
            Path(args.result_json).write_text(json.dumps(results[0]))
            return 0
    for r in results:
        print(f"{r['impl']:>5} {r['algo']}-{r['model']} on {r['env']} ({r['obs']}): {fmt_rate(r['steps_per_s'])} steps/s "
              f"({fmt_rate(r['steps_per_cpu_s'])} per CPU s), "
              f"{r['steps']} steps in {r['seconds']:.1f} s, {r['updates']} updates, peak RSS {r['peak_rss_mb']:.0f} MB")
    if len(results) == 2:
        a, b = results
        print(f"avlib / sb3 = {a['steps_per_s'] / b['steps_per_s']:.2f}x in steps per wall second, "
              f"{a['steps_per_cpu_s'] / b['steps_per_cpu_s']:.2f}x in steps per CPU second")
    _record(results, Path(args.out) if args.out else None)
    return 0


def _side_by_side(args: argparse.Namespace) -> list[dict[str, Any]]:
    runs: dict[str, list[dict[str, Any]]] = {"avlib": [], "sb3": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(max(1, args.repeat)):
            for impl in ("avlib", "sb3") if k % 2 == 0 else ("sb3", "avlib"):
                out = Path(tmp) / f"{impl}{k}.json"
                cmd = [*child_command("avlib.bench.train_speed"), *_forward(args), "--impl", impl, "--result-json",
                       str(out)]
                subprocess.run(cmd, check=True)
                runs[impl].append(json.loads(out.read_text()))
    merged = []
    for rs in runs.values():
        best = dict(rs[0])
        best["steps_per_s"] = statistics.median(r["steps_per_s"] for r in rs)
        best["seconds"] = statistics.median(r["seconds"] for r in rs)
        best["steps_per_cpu_s"] = statistics.median(r["steps_per_cpu_s"] for r in rs)
        best["cpu_s"] = statistics.median(r["cpu_s"] for r in rs)
        best["peak_rss_mb"] = max(r["peak_rss_mb"] for r in rs)
        best["repeats"] = len(rs)
        merged.append(best)
    return merged


def _forward(args: argparse.Namespace) -> list[str]:
    out = ["--env", args.env, "--algo", args.algo, "--model", args.model, "--steps", str(args.steps), "--seed",
           str(args.seed), "--device", args.device, "--schedule", args.schedule]
    return out + params_flags(args) + optional_flags((("--env-kwargs", args.env_kwargs), ("--threads", args.threads),
                                                      ("--precision", args.precision)), args.trace)


def _measure(args: argparse.Namespace, impl: str) -> dict[str, Any]:
    import resource

    import torch

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    spec = bench_spec(args, args.seed, episodes=1)
    t = (_time_avlib if impl == "avlib" else _time_sb3)(spec, args)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux
    return {"env": args.env, "obs": "x".join(map(str, t["obs_shape"])), "algo": args.algo, "model": args.model,
            "impl": impl, "precision": spec.models.precision if impl == "avlib" else "fp32",
            "schedule": args.schedule if impl == "avlib" else "steps", "settings": " ".join(args.overrides or []),
            "steps": t["steps"],
            "seconds": t["seconds"], "steps_per_s": t["steps"] / t["seconds"], "cpu_s": t["cpu_s"],
            "steps_per_cpu_s": t["steps"] / t["cpu_s"], "updates": t["updates"], "peak_rss_mb": peak,
            "threads": torch.get_num_threads(), "device": t["device"], "repeats": 1}


def _time_avlib(spec, args: argparse.Namespace) -> dict[str, Any]:
    import time

    from avlib.train.build import build_collector, build_learner
    from avlib.train.loop import resolve_device

    device = resolve_device(args.device)
    factory, algo = build_learner(spec, device)
    collector = build_collector(spec, factory, algo, device)
    envs = collector.envs
    obs_space = envs.single_observation_space
    steps, seconds, episode = 0, 0.0, 0
    continuous = args.schedule == "steps"
    cpu0 = time.process_time()
    try:
        while steps < args.steps:
            stats = collector.run_episode(episode, max_steps=args.steps - steps, continuous=continuous)
            steps += stats.steps
            seconds += stats.collect_s + stats.update_s
            episode += 1
    finally:
        cpu_s = time.process_time() - cpu0
        envs.close()
    return {"steps": steps, "seconds": seconds, "cpu_s": cpu_s, "updates": algo.updates, "obs_shape": obs_space.shape,
            "device": str(device)}


def _time_sb3(spec, args: argparse.Namespace) -> dict[str, Any]:
    import math
    import time

    model, hwc = sb3_model(spec, args)
    start, cpu0 = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=args.steps)
    seconds, cpu_s = time.perf_counter() - start, time.process_time() - cpu0
    model.get_env().close()
    # Optimizer steps, as avlib counts them: SB3's PPO counts epochs, each of ceil(batch / minibatch) steps.
    cfg = getattr(spec.algos, spec.algo)
    updates = model._n_updates
    if spec.algo == "ppo":
        updates *= math.ceil(cfg.n_steps / cfg.minibatch_size)
    return {"steps": int(model.num_timesteps), "seconds": seconds, "cpu_s": cpu_s, "updates": updates,
            "obs_shape": hwc.shape, "device": str(model.device)}


def sb3_model(spec, args: argparse.Namespace) -> tuple[Any, Any]:
    """SB3's PPO/A2C/SAC/TD3 with avlib's encoder as features extractor and avlib's hyperparameters.

    Raises:
        ValueError: an algorithm SB3 has no counterpart of here (REINFORCE, DDPG).
    """
    import math

    import gymnasium
    import numpy as np
    import torch
    from stable_baselines3 import A2C, PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from avlib.train.envs import env_factory, probe_spaces

    if spec.algo not in SB3_ALGORITHMS:
        raise ValueError(f"--impl sb3 supports {', '.join(SB3_ALGORITHMS)}, not {spec.algo!r}")
    factory = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)
    hwc, act_space = probe_spaces(factory)
    reference = create_policy(spec.model, hwc, act_space, spec.models)

    class AvlibEncoder(BaseFeaturesExtractor):
        """avlib's encoder as SB3's features extractor; SB3 hands it CHW images, the encoder reads HWC."""

        def __init__(self, observation_space: gymnasium.spaces.Box) -> None:
            encoder = create_policy(spec.model, hwc, act_space, spec.models).encoder
            super().__init__(observation_space, encoder.features_dim)
            self.encoder = encoder

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            return self.encoder(obs.permute(0, 2, 3, 1))

    def make_env() -> gymnasium.Env:
        one = np.ones(act_space.shape, np.float32)  # the same [-1, 1] action scale as avlib's policy
        return gymnasium.wrappers.RescaleAction(factory(), -one, one)

    cfg = getattr(spec.algos, spec.algo)
    n_envs = cfg.num_envs
    vec_cls = SubprocVecEnv if cfg.vector == "async" and n_envs > 1 else DummyVecEnv
    env = make_vec_env(make_env, n_envs=n_envs, seed=spec.seed, vec_env_cls=vec_cls)
    head = reference.actor[0].out_features
    if spec.algo in ("sac", "td3"):
        return _silent(_sb3_off_policy(spec, cfg, env, AvlibEncoder, head, type(reference.actor[1]), args.device)), hwc
    policy_kwargs = {"features_extractor_class": AvlibEncoder, "net_arch": {"pi": [head], "vf": [head]},
                     "activation_fn": type(reference.actor[1]), "normalize_images": False,
                     "log_std_init": math.log(spec.models.init_sigma), "optimizer_class": torch.optim.Adam}
    common = {"learning_rate": spec.lr, "n_steps": cfg.n_steps, "gamma": cfg.gamma, "gae_lambda": cfg.gae_lambda,
              "ent_coef": cfg.ent_coef, "vf_coef": cfg.vf_coef, "max_grad_norm": cfg.max_grad_norm, "seed": spec.seed,
              "device": args.device, "policy_kwargs": policy_kwargs, "verbose": 0}
    if spec.algo == "ppo":
        return _silent(PPO("MlpPolicy", env, batch_size=cfg.minibatch_size, n_epochs=cfg.epochs, clip_range=cfg.clip,
                           normalize_advantage=cfg.normalize_advantage, **common)), hwc
    return _silent(A2C("MlpPolicy", env, use_rms_prop=False, normalize_advantage=False, **common)), hwc


def _silent(model: Any) -> Any:
    """``model`` with a logger that writes nothing: left to itself, SB3's ``learn`` makes an empty
    ``SB3-<date>`` folder in the temporary directory on every call."""
    from stable_baselines3.common.logger import Logger

    model.set_logger(Logger(folder=None, output_formats=[]))
    return model


def _sb3_off_policy(spec, cfg, env, encoder: type, head: int, activation: type, device: str) -> Any:
    """SB3's SAC or TD3 on ``env`` with avlib's replay settings, one shared encoder and heads of width ``head``."""
    import numpy as np
    from stable_baselines3 import SAC, TD3
    from stable_baselines3.common.noise import NormalActionNoise

    policy_kwargs = {"features_extractor_class": encoder, "net_arch": [head], "activation_fn": activation,
                     "normalize_images": False, "share_features_extractor": True, "n_critics": 2}
    common = {"learning_rate": spec.lr, "buffer_size": cfg.buffer_size, "learning_starts": cfg.learning_starts,
              "batch_size": cfg.batch_size, "tau": cfg.tau, "gamma": cfg.gamma, "train_freq": cfg.train_freq,
              "gradient_steps": cfg.gradient_steps, "seed": spec.seed, "device": device,
              "policy_kwargs": policy_kwargs, "verbose": 0}
    if spec.algo == "sac":
        ent = f"auto_{cfg.alpha}" if cfg.autotune else cfg.alpha
        target = "auto" if cfg.target_entropy is None else cfg.target_entropy
        return SAC("MlpPolicy", env, ent_coef=ent, target_entropy=target, **common)
    dim = env.action_space.shape[0]
    noise = NormalActionNoise(np.zeros(dim), cfg.exploration_noise * np.ones(dim))
    return TD3("MlpPolicy", env, action_noise=noise, policy_delay=cfg.policy_delay,
               target_policy_noise=cfg.target_policy_noise, target_noise_clip=cfg.target_noise_clip, **common)


def _record(results: list[dict[str, Any]], out_dir: Path | None) -> None:
    import csv

    out = out_dir or paths.BENCH
    path = out / "train_speed.csv"
    rows: list[dict[str, Any]] = []
    if path.exists():
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
    def identity(row: dict[str, Any]) -> tuple[str, ...]:  # what a row measured; older rows lack "settings"
        return tuple(str(row.get(k) or "") for k in ("env", "obs", "algo", "model", "impl", "precision", "schedule",
                                                      "settings", "device"))

    fresh = {identity(r): r for r in results}
    rows = [r for r in rows if identity(r) not in fresh] + results
    rows.sort(key=identity)
    with avio.atomic_open(path, "w") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    lines = ["# Training throughput", "", "Written by `avlib bench train` (evaluation episodes excluded). Rows of one "
             "`--impl both` run were measured side by side (alternating subprocesses, median of `repeats`); other rows "
             "are single runs, so on a shared machine compare them with care. `settings`: the `--set` values a row was "
             "measured with (empty: `params.yaml` as it is; only such rows feed the stage estimates).", "",
             "| env | obs | algo | model | impl | precision | schedule | settings | device | threads | steps | steps/s | "
             "steps/CPU s | opt. steps | peak RSS MB | repeats |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['env']} | {r['obs']} | {r['algo']} | {r['model']} | {r['impl']} | {r['precision']} | "
                     f"{r.get('schedule', '')} | {r.get('settings') or ''} | "
                     f"{r['device']} | {r['threads']} | {r['steps']} | {fmt_rate(r['steps_per_s'])} | "
                     f"{fmt_rate(r.get('steps_per_cpu_s'))} | {r['updates']} | "
                     f"{float(r['peak_rss_mb']):.0f} | {r.get('repeats', 1)} |")
    avio.write_text(out / "train_speed.md", "\n".join(lines) + "\n")

