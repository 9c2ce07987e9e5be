"""``avlib sweep``: the training matrix on this machine or a Ray cluster, each trial recorded by DVC."""

from __future__ import annotations

import argparse

from avlib.commands.runner import runner_of


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``avlib sweep`` to ``parser``."""
    parser.add_argument("--backend", default="local", choices=("local", "ray"),
                        help="local: child processes here; ray: Ray tasks (default: local)")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="a running Ray cluster's address (host:port of its head, or 'auto'); default with "
                             "--backend ray: a Ray instance started on this machine")
    parser.add_argument("--cpus-per-trial", type=float, default=1.0, metavar="N",
                        help="CPUs one trial reserves (default 1; its torch threads stay protocol.threads)")
    parser.add_argument("--gpus-per-trial", type=float, default=0.0, metavar="F",
                        help="GPUs one Ray trial reserves; a fraction packs several trials on one GPU (default 0)")
    parser.add_argument("--jobs", type=int, default=None, help="local backend: trials at once (default: cores / N)")
    parser.add_argument("--profile", default=None, help="run another profile of params.yaml in build/profile-<name>/")
    parser.add_argument("--only", nargs="+", metavar="PATTERN", default=None,
                        help="only the stages these shell-style patterns pick, by stage name (train@exp1-2) "
                             "or run (vista/a2c-cnn, vista/a2c-cnn/trial2)")
    parser.add_argument("--plan", action="store_true", help="print the plan and its time estimates; run nothing")
    parser.add_argument("--yes", action="store_true",
                        help="also train the stages estimated to take longer than a day of one core (or without a "
                             "measurement); without it they are listed at the end and left untrained")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from avlib.sweep import sweep

    with runner_of(args):
        return sweep(backend=args.backend, address=args.address, cpus_per_trial=args.cpus_per_trial,
                     gpus_per_trial=args.gpus_per_trial, jobs=args.jobs, profile=args.profile, only=args.only,
                     plan_only=args.plan, yes=args.yes)
