"""The ``avlib`` command line: one subcommand per job of the compendium.

Each subcommand lives in ``avlib.commands.<name>`` and exposes ``register(parser)``. A command line imports only
the module of the subcommand it names (``avlib --help`` none), so it answers at once and a pipeline stage run as a
subcommand (``avlib baselines``) depends on that module alone.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from avlib import __version__
from avlib.schema import ParamsError

COMMANDS = {
    "traces": "record, check and summarize VISTA-format driving traces",
    "train": "train one (env, algorithm, model, seed) run by the paper's Algorithm 1",
    "bench": "measure environment, training and view-synthesis speed and fidelity",
    "baselines": "the zero action and scripted drivers on the protocol's evaluation seeds (reference lines)",
    "analyze": "Table 1 and the statistics beyond it, from a folder of runs",
    "params": "validate and show params.yaml",
    "reproduce": "the whole pipeline, training trials in parallel and recorded by DVC (make reproduce)",
    "sweep": "the training trials on this machine or a Ray cluster, each recorded by DVC",
}


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser: every subcommand listed, and the options of ``only`` (default: of every subcommand)."""
    parser = argparse.ArgumentParser(prog="avlib", description="Policy-gradient deep RL benchmarks on driving simulators.")
    parser.add_argument("--version", action="version", version=_version())
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, help_text in COMMANDS.items():
        command = sub.add_parser(name, help=help_text, description=help_text)
        if only is None or name == only:
            importlib.import_module(f"avlib.commands.{name}").register(command)
    return parser


def named_command(argv: list[str]) -> str:
    """The subcommand ``argv`` names (its first word that is one), or ``""``."""
    return next((word for word in argv if word in COMMANDS), "")


def _version() -> str:
    return f"avlib {__version__}"


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (2 for bad input, with one clear line on stderr)."""
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(named_command(argv)).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ParamsError, FileNotFoundError, ValueError) as exc:
        # Bad input of the user's: one line naming what is wrong, not a traceback.
        print(f"avlib {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        if exc.args:  # a command that stopped cleanly says what it kept and how to go on
            print(f"avlib {args.command}: {exc}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
