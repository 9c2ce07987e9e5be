"""``avlib bench``: speed and fidelity measurements.

Each benchmark is a module of :mod:`avlib.bench` with ``add_arguments(parser)`` and ``run(args) -> int``;
they import their heavy dependencies inside ``run``.
"""

from __future__ import annotations

import argparse
import importlib

BENCHMARKS = {
    "env": ("avlib.bench.env_speed", "environment steps/s and the per-step time split"),
    "train": ("avlib.bench.train_speed", "training steps/s and peak memory (optionally against Stable-Baselines3)"),
    "learning": ("avlib.bench.learning", "learning curves of avlib and Stable-Baselines3 side by side, per seed"),
    "schedule": ("avlib.bench.schedule", "PPO's updates under each update schedule (algos.ppo.episode_end)"),
    "readings": ("avlib.bench.readings", "untrained policy and baselines under each reading of the paper (VISTA task)"),
    "fidelity": ("avlib.bench.fidelity", "PSNR of both synthesis conventions against the true view (or the real VISTA) "
                 "as the offset grows"),
    "ablation": ("avlib.bench.ablation", "one factor at a time from the authors' protocol back to avlib's earlier reading "
                 "(VISTA obstacle task): learning curves and a common yardstick"),
    "sweep": ("avlib.bench.sweep_wall", "wall time of a profile's training matrix: serial, parallel and on Ray"),
    "transfer": ("avlib.bench.transfer", "trained policies driven in avlib's env and in the real VISTA on the same seeds "
                 "(sim-to-sim transfer)"),
}


def register(parser: argparse.ArgumentParser) -> None:
    """Add one sub-subcommand per benchmark."""
    sub = parser.add_subparsers(dest="benchmark", metavar="BENCHMARK", required=True)
    for name, (module_name, help_text) in BENCHMARKS.items():
        module = importlib.import_module(module_name)
        bench = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(bench)
        bench.set_defaults(func=module.run)
