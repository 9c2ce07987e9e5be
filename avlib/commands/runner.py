"""What a command that trains the matrix (``reproduce``, ``sweep``) runs inside.

A module of its own, not the package's ``__init__``: every subcommand imports the package, and the ``baselines``
stage, which runs one, depends only on the modules it imports (``dvc.yaml``).
"""

from __future__ import annotations

import argparse
import contextlib

from avlib import paths, project_lock


def runner_of(args: argparse.Namespace) -> contextlib.AbstractContextManager:
    """The project's runner lock (one runner per project), or nothing under ``--plan``, which only reads; ``--jobs``
    checked first.

    Raises:
        ValueError: ``--jobs`` is below 1.
    """
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs} must be at least 1")
    return contextlib.nullcontext() if args.plan else project_lock.held(paths.ROOT)
