"""``avlib bench env ID``: environment steps per second and where each step's time goes.

Every avlib environment keeps ``step_timings`` — seconds spent per phase since construction (VISTA:
dynamics, synthesis, obstacle, reward; Racecar: physics, camera, reward). This benchmark steps an
environment with a fixed, seeded action sequence on one thread and reports the rate and the split.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import avlib  # noqa: F401  (registers the environments)
from avlib.io import write_text


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``avlib bench env``."""
    parser.add_argument("env_id", metavar="ID", help="environment id, e.g. avlib/VistaLaneObstacle-v0")
    parser.add_argument("--steps", type=int, default=2000, help="environment steps to time (default 2000)")
    parser.add_argument("--warmup", type=int, default=50, help="untimed steps first (default 50)")
    parser.add_argument("--trace", action="append", default=None, metavar="DIR", help="VISTA trace folder (repeatable)")
    parser.add_argument("--obs", default=None, help="observation kind for VISTA envs: cnn or vit")
    parser.add_argument("--image-size", type=int, default=None, help="camera size for the Racecar env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="OpenCV/torch threads (default 1: one core)")
    parser.add_argument("--out", type=Path, default=None,
                        help="append the result as a JSON line to this file (a folder gets env_speed.jsonl inside)")


def _env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    if args.trace:
        kwargs["trace_paths"] = args.trace
    if args.obs:
        kwargs["obs"] = args.obs
    if args.image_size:
        kwargs["image_size"] = args.image_size
    return kwargs


def measure(env_id: str, steps: int, warmup: int = 50, seed: int = 0, **env_kwargs: Any) -> dict[str, Any]:
    """Step ``env_id`` ``steps`` times with small seeded random actions; reset whenever an episode ends.

    Returns:
        A dict with ``steps_per_s`` (wall clock), ``steps_per_cpu_s`` (process CPU time, which other load on the
        machine barely moves), ``ms_per_step``, ``resets``, the 1-minute load average and ``split_ms`` (mean
        milliseconds per step of each phase the environment reports in ``step_timings``).
    """
    import gymnasium
    import numpy as np

    env = gymnasium.make(env_id, **env_kwargs)
    rng = np.random.default_rng(seed)
    low, high = env.action_space.low, env.action_space.high
    scale = 0.1 * (high - low) / 2  # gentle actions keep the car on the road, so resets stay rare

    def run(n: int) -> tuple[float, float, int]:
        resets = 0
        env.reset(seed=seed)
        start, cpu_start = time.perf_counter(), time.process_time()
        for _ in range(n):
            action = np.clip(rng.normal(0.0, 1.0, env.action_space.shape) * scale, low, high).astype(env.action_space.dtype)
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
                resets += 1
        return time.perf_counter() - start, time.process_time() - cpu_start, resets

    run(warmup)
    timings = env.unwrapped.step_timings
    before = dict(timings)
    elapsed, cpu, resets = run(steps)
    split = {k: 1e3 * (timings[k] - before.get(k, 0.0)) / steps for k in timings}
    env.close()
    return {
        "env_id": env_id,
        "env_kwargs": {k: v for k, v in env_kwargs.items() if k != "trace_paths"},
        "steps": steps,
        "steps_per_s": steps / elapsed,
        "steps_per_cpu_s": steps / cpu,  # robust to other load on a shared machine (one thread)
        "ms_per_step": 1e3 * elapsed / steps,
        "load_avg_1min": os.getloadavg()[0],
        "resets": resets,
        "split_ms": split,
        "other_ms": 1e3 * elapsed / steps - sum(split.values()),
    }


def run(args: argparse.Namespace) -> int:
    """Entry point of ``avlib bench env``."""
    import cv2
    import torch

    cv2.setNumThreads(args.threads)
    torch.set_num_threads(args.threads)
    result = measure(args.env_id, args.steps, args.warmup, args.seed, **_env_kwargs(args))
    print(f"{result['env_id']}: {result['steps_per_s']:.0f} steps/s wall, {result['steps_per_cpu_s']:.0f} per CPU second "
          f"({result['ms_per_step']:.3f} ms/step, {result['resets']} resets, {args.threads} thread(s), "
          f"load average {result['load_avg_1min']:.1f})")
    for phase, ms in {**result["split_ms"], "other": result["other_ms"]}.items():
        print(f"  {phase:<10} {ms:8.3f} ms/step  {100 * ms / result['ms_per_step']:5.1f} %")
    if args.out:
        out = args.out / "env_speed.jsonl" if args.out.is_dir() or not args.out.suffix else args.out
        previous = out.read_text() if out.exists() else ""
        write_text(out, previous + json.dumps(result) + "\n")
    return 0
