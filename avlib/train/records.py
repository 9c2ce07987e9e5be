"""The run folder's tables and metadata: ``episodes.csv`` and ``run.json``."""

from __future__ import annotations

import csv
import io
import math
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

import avlib
from avlib import io as avio
from avlib import paths

PROTOCOL_COLUMNS = ("episode", "train_return", "train_steps", "train_episodes", "eval_return", "eval_steps",
                    "eval_completion", "eval_terminal", "eval_distance_m", "env_steps", "updates")
"""The first ``episodes.csv`` columns, the same for every algorithm (1-based ``episode``)."""
TIME_COLUMNS = ("train_s", "eval_s", "wall_s")
"""Wall-clock columns, last: the only ones that differ between two runs of the same seed."""


def columns(diagnostics: tuple[str, ...]) -> tuple[str, ...]:
    """``episodes.csv`` columns of a run whose algorithm reports ``diagnostics`` (its ``Algorithm.diagnostics``)."""
    return PROTOCOL_COLUMNS + tuple(diagnostics) + TIME_COLUMNS


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float):
        return repr(value)  # shortest exact round-trip, so equal runs give byte-equal files
    return str(value)


def csv_text(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    """The CSV text of ``rows`` (missing values and NaN are empty cells, floats exact)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue()


def write_csv(path: Path, rows: list[dict[str, Any]], columns: tuple[str, ...]) -> None:
    """Rewrite ``episodes.csv`` atomically."""
    avio.write_text(path, csv_text(rows, columns))


def count_rows(path: Path) -> int:
    """How many episode rows ``episodes.csv`` holds (0 when it is missing; every line after the header counts)."""
    try:
        with open(path, "rb") as fh:
            return max(0, sum(1 for line in fh if line.strip()) - 1)
    except FileNotFoundError:
        return 0


def environment_info() -> dict[str, Any]:
    """Package versions, platform, vector instruction sets and git commit, for ``run.json``.

    Taken once when a run starts or resumes (a sitting, see :func:`sitting`), so the commit is the code that
    trains, not whatever the repository holds when a later ``run.json`` is written.
    """
    import gymnasium
    import numpy
    import torch

    return {"python": sys.version.split()[0], "platform": platform.platform(), "avlib": avlib.__version__,
            "torch": str(torch.__version__), "numpy": numpy.__version__, "gymnasium": gymnasium.__version__,
            "torch_threads": torch.get_num_threads(), "cpu_simd": cpu_simd(), "git_commit": _git_commit()}


def cpu_simd() -> dict[str, Any]:
    """The vector instruction sets numpy and torch dispatch to on this CPU. Each picks its kernels by them, so two
    runs of one seed on machines where these differ may differ in the last bits (and from there on). Where they
    agree, with the pinned library versions, runs have been bit-identical (``tests/test_onpolicy_reference.py``
    compares against runs recorded on another machine)."""
    import torch

    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:  # another numpy layout: say so rather than guess
        numpy_simd = None
    else:
        numpy_simd = [target for target in __cpu_dispatch__ if __cpu_features__.get(target)]
    return {"numpy": numpy_simd, "torch": torch.backends.cpu.get_cpu_capability()}


CODE_PATHS = ("avlib", "notebooks", "params.yaml", "dvc.yaml")
"""What decides how a run trains: uncommitted changes here mark its commit ``-dirty`` (changes elsewhere, such as
the run folders and ``dvc.lock`` a pipeline rewrites as it goes, do not)."""


def sitting(first_episode: int, device: str) -> dict[str, Any]:
    """One stretch of a run on one machine: from its ``first_episode`` (1-based) on, trained on ``device`` with
    :func:`environment_info`. A run resumed elsewhere has several, and is fixed bit for bit only where each
    sitting's ``cpu_simd`` is matched."""
    return {"first_episode": first_episode, "device": device, "environment": environment_info()}


def _git_commit() -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(paths.ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    commit = out.stdout.strip()
    if out.returncode != 0 or not commit:
        return None
    dirty = subprocess.run(["git", "-C", str(paths.ROOT), "status", "--porcelain", "--untracked-files=no", "--",
                            *CODE_PATHS], capture_output=True, text=True, timeout=10, check=False).stdout.strip()
    return commit + ("-dirty" if dirty else "")
