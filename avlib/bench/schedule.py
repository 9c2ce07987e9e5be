"""``avlib bench schedule``: what each PPO update schedule (``algos.ppo.episode_end``) does to the updates.

Trains the protocol's PPO run (``params.yaml``, one seed) for ``--episodes`` episodes once per schedule and records
every update's batch size and diagnostics: how many updates learn from a short tail, and how far each update moves
the policy (approx_kl, clip fraction) and with what gradient norm (before any clipping). Results:
``<out>/ppo_schedule.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path
from typing import Any

from avlib import config
from avlib.io import write_text

SCHEDULES = ("update", "carry")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``avlib bench schedule``."""
    parser.add_argument("--env", default="avlib/VistaLaneObstacle-v0", help="Gymnasium id (default: the paper's task)")
    parser.add_argument("--model", default="cnn", help="cnn, vit or resnet50")
    parser.add_argument("--episodes", type=int, default=40, help="training episodes per schedule (default 40)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--trace", action="append", default=None, metavar="DIR", help="VISTA trace folder (repeatable)")
    parser.add_argument("--out", type=Path, default=Path("bench"), help="folder for ppo_schedule.{json,md}")


def measure(env_id: str, model: str, episodes: int, seed: int, traces: list[str] | None,
            schedule: str) -> dict[str, Any]:
    """One PPO run under ``schedule``; the distribution of its updates."""
    import numpy as np
    import torch

    from avlib.train import Trainer, run_spec

    torch.set_num_threads(1)
    params = config.load()
    params.algos.ppo.episode_end = schedule
    spec = run_spec(params, env_id, "ppo", model, seed, episodes=episodes, traces=traces)
    sizes, diagnostics = [], []
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(spec, Path(tmp) / "run", device="cpu")
        update = trainer.algo.update

        def recorded(batch: Any) -> dict[str, float]:
            result = update(batch)
            sizes.append(len(batch))
            diagnostics.append(result)
            return result

        trainer.algo.update = recorded
        trainer.run(progress=False)
        steps = trainer.env_steps
    n = np.array(sizes)
    kl, clip = (np.array([d[k] for d in diagnostics]) for k in ("approx_kl", "clip_frac"))
    return {"schedule": schedule, "episodes": episodes, "env_steps": int(steps), "updates": int(n.size),
            "share_under_32": float((n < 32).mean()), "share_under_8": float((n < 8).mean()),
            "approx_kl_median": float(np.median(kl)), "clip_frac_median": float(np.median(clip)),
            "clip_frac_max": float(clip.max()),
            "grad_norm_median": float(np.median([d["grad_norm"] for d in diagnostics]))}


def markdown(rows: list[dict[str, Any]], command: str) -> str:
    """The rows as a Markdown table under the command that produced them."""
    keys = list(rows[0])
    lines = [f"`{command}`", "", "| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(f"{v:.3f}" if isinstance(v, float) else str(v) for v in r.values()) + " |")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    """Measure both schedules and write ``ppo_schedule.{json,md}``."""

    rows = [measure(args.env, args.model, args.episodes, args.seed, args.trace, s) for s in SCHEDULES]
    traces = " ".join(f"--trace {t}" for t in args.trace or [])
    command = f"avlib bench schedule --env {args.env} --model {args.model} --episodes {args.episodes} " \
              f"--seed {args.seed} {traces}".strip()
    write_text(args.out / "ppo_schedule.json", json.dumps(rows, indent=2) + "\n")
    write_text(args.out / "ppo_schedule.md", markdown(rows, command))
    print(markdown(rows, command))
    return 0
