"""Subcommands of the ``avlib`` command line (see :mod:`avlib.cli`)."""

from __future__ import annotations

import argparse
import contextlib

from avlib import paths, project_lock


def runner_of(args: argparse.Namespace) -> contextlib.AbstractContextManager:
    """What a command that trains the matrix (``reproduce``, ``sweep``) runs inside, its ``--jobs`` checked first.

    The project's runner lock (one runner per project), or nothing under ``--plan``, which only reads.

    Raises:
        ValueError: ``--jobs`` is below 1.
    """
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs} must be at least 1")
    return contextlib.nullcontext() if args.plan else project_lock.held(paths.ROOT)
