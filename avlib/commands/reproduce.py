"""``avlib reproduce``: the whole pipeline with the training trials in parallel (what ``make reproduce`` runs)."""

from __future__ import annotations

import argparse

from avlib.commands.runner import runner_of


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``avlib reproduce`` to ``parser``."""
    parser.add_argument("--jobs", type=int, default=None, help="training trials at once (default: one per core)")
    parser.add_argument("--profile", default=None,
                        help="run another profile of params.yaml (quick, smoke) in build/profile-<name>/, leaving "
                             "the committed results alone")
    parser.add_argument("--plan", action="store_true", help="print the plan and its time estimates; run nothing")
    parser.add_argument("--no-training", action="store_true",
                        help="train nothing: rebuild the analysis and paper/ from the runs in data/runs (make paper)")
    parser.add_argument("--only", nargs="+", metavar="PATTERN", default=None,
                        help="train only the stages these shell-style patterns pick, by stage name "
                             "(train@exp1-2) or run (vista/a2c-cnn, vista/a2c-cnn/trial2); the paper is "
                             "not rebuilt")
    parser.add_argument("--restart", nargs="+", metavar="PATTERN", default=None,
                        help="train these stages (same patterns as --only) from the start, whatever their state: "
                             "the only way a committed run is replaced")
    parser.add_argument("--yes", action="store_true",
                        help="also train the stages estimated to take longer than a day of this machine (or without "
                             "a measurement); without it they are listed at the end and left untrained")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from avlib.reproduce import reproduce

    with runner_of(args):
        return reproduce(jobs=args.jobs, profile=args.profile, plan_only=args.plan, training=not args.no_training,
                         only=args.only, restart=args.restart, yes=args.yes)
