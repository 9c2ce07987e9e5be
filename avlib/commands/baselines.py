"""``avlib baselines``: the zero action and the scripted drivers on the protocol's evaluation seeds."""

from __future__ import annotations

import argparse
from pathlib import Path

from avlib.config import SUITES


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``avlib baselines`` to ``parser``."""
    parser.add_argument("--out", type=Path, required=True, help="folder for <suite>.csv (pipeline: data/baselines)")
    parser.add_argument("--episodes", type=int, default=10,
                        help="evaluation episodes per profile seed (default 10: the runs' first 10 evaluation seeds)")
    parser.add_argument("--only", nargs="+", choices=list(SUITES), default=list(SUITES), help="suites to evaluate")
    parser.add_argument("--trace", action="append", default=None, metavar="DIR",
                        help="VISTA trace folder (repeatable; default the hard trace of params.yaml)")
    parser.add_argument("--params", default=None, metavar="FILE", help="params file (default: params.yaml)")
    parser.add_argument("--profile", default=None, help="override the params file's profile")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from avlib import baselines, config

    if args.episodes < 1:
        raise ValueError(f"--episodes {args.episodes} must be at least 1")
    params = config.load(args.params, profile=args.profile)
    for label in args.only:
        suite = SUITES[label]
        rows = baselines.baseline_episodes(params, suite.envs, episodes=args.episodes, env_overrides=suite.overrides,
                                           traces=args.trace, label=label)
        path = baselines.write_rows(rows, args.out / f"{label}.csv")
        means = {b: sum(r["return"] for r in rows if r["baseline"] == b) / max(1, sum(r["baseline"] == b for r in rows))
                 for b in baselines.BASELINES}
        print(f"{path}: {len(rows)} episodes; mean return " + ", ".join(f"{b} {m:.1f}" for b, m in means.items()))
    return 0
