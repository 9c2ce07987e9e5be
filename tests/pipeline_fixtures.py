"""Helpers of the tests that run the real pipeline (``conftest.py`` builds its shared fixtures from them)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent
"""This venv's programs (dvc, papermill, avlib, ray)."""
KEEP_VENV = ["-o", ".venv/.avlib-installed"]
"""``make`` options for the clone: its ``.venv`` is this venv, so make must never reinstall it from the clone (the
editable install of avlib would then point into the clone, for every later use of this venv)."""


def sh(cmd: list[str], cwd: Path, env: dict[str, str], timeout: int = 1800) -> str:
    """Run ``cmd``; its stdout and stderr, after asserting that it succeeded (the tail of both if not)."""
    result = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, f"{' '.join(cmd)} failed:\n{result.stdout[-4000:]}\n{result.stderr[-4000:]}"
    return result.stdout + result.stderr
