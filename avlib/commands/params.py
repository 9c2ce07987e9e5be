"""``avlib params``: validate and show the experiment configuration."""

from __future__ import annotations

import argparse

from avlib import config


def register(parser: argparse.ArgumentParser) -> None:
    """Add ``check`` and ``show`` to ``parser``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = sub.add_parser("check", help="validate a params file; exit 2 with the bad key named")
    check.add_argument("file", nargs="?", default=None, help="params file (default: params.yaml at the repository root)")
    check.set_defaults(func=_check)
    show = sub.add_parser("show", help="print the resolved parameters (defaults filled in)")
    show.add_argument("file", nargs="?", default=None, help="params file (default: params.yaml)")
    show.add_argument("--profile", default=None, help="override the file's profile")
    show.set_defaults(func=_show)


def _check(args: argparse.Namespace) -> int:
    params = config.load(args.file)
    budgets = " / ".join(f"{params.episodes(s)} {s}" for s in params.suites)
    print(f"{args.file or 'params.yaml'}: ok (profile {params.profile}: {budgets} episodes, seeds {params.budget.seeds})")
    return 0


def _show(args: argparse.Namespace) -> int:
    print(config.dump(config.load(args.file, profile=args.profile)), end="")
    return 0
