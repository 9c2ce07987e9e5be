"""``avlib baselines``: the zero action and the scripted drivers on the protocol's evaluation seeds."""

from __future__ import annotations

import argparse
from pathlib import Path

from avlib import baselines, config


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``avlib baselines`` to ``parser``."""
    parser.add_argument("--out", type=Path, required=True, help="folder for <suite>.csv (pipeline: data/baselines)")
    parser.add_argument("--episodes", type=int, default=10,
                        help="evaluation episodes per profile seed (default 10: the runs' first 10 evaluation seeds)")
    parser.add_argument("--only", nargs="+", default=None, metavar="SUITE",
                        help="suites to evaluate (default: every suite with experiments that the profile runs)")
    parser.add_argument("--trace", action="append", default=None, metavar="DIR",
                        help="VISTA trace folder (repeatable; default the hard trace of params.yaml)")
    parser.add_argument("--params", default=None, metavar="FILE", help="params file (default: params.yaml)")
    parser.add_argument("--profile", default=None, help="override the params file's profile")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError(f"--episodes {args.episodes} must be at least 1")
    params = config.load(args.params, profile=args.profile)
    with_runs = [s for s in params.suites if params.suite_experiments(s) and params.episodes(s) > 0]
    unknown = [s for s in args.only or [] if s not in with_runs]
    if unknown:
        raise ValueError(f"--only {unknown[0]}: not a suite the profile runs experiments of; choose from "
                         f"{', '.join(with_runs)}")
    for suite in args.only or with_runs:
        rows = baselines.baseline_episodes(params, suite, episodes=args.episodes, traces=args.trace)
        path = baselines.write_rows(rows, args.out / f"{suite}.csv")
        means = {b: sum(r["return"] for r in rows if r["baseline"] == b) / max(1, sum(r["baseline"] == b for r in rows))
                 for b in baselines.BASELINES}
        print(f"{path}: {len(rows)} episodes; mean return " + ", ".join(f"{b} {m:.1f}" for b, m in means.items()))
    return 0
