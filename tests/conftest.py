"""Fixtures shared by the test modules that run the real pipeline (``test_pipeline.py``, ``test_sweep.py``).

Session-scoped, so the smoke-profile pipeline runs once for all of them.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from pipeline_fixtures import BIN, KEEP_VENV, sh

from avlib import paths


@pytest.fixture(scope="session")
def clone(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """What a fresh clone holds (tracked and untracked-but-not-ignored files, the committed runs and ``dvc.lock``
    included), as its own git repository, with this venv as its ``.venv``."""
    root = tmp_path_factory.mktemp("compendium")
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=paths.ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for name in filter(None, files):
        src = paths.ROOT / name
        if src.is_file():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, root / name)
    (root / ".venv").symlink_to(BIN.parent)
    env = dict(os.environ, AVLIB_ROOT=str(root), PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}", PYTHONHASHSEED="0")
    for cmd in (["git", "init", "-q"], ["git", "add", "-A"],
                ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "copy"]):
        sh(cmd, root, env)
    return root, env


@pytest.fixture(scope="session")
def repo(clone: tuple[Path, dict[str, str]]) -> tuple[Path, dict[str, str]]:
    """The README's small-budget command run in the clone: ``make reproduce PROFILE=smoke JOBS=2`` (the whole
    pipeline in ``build/profile-smoke``, training trials two at a time); returns that copy and its environment."""
    root, env = clone
    committed = sh(["git", "status", "--porcelain", "--", "data", "paper", "dvc.lock", "params.yaml"], root, env)
    out = sh(["make", *KEEP_VENV, "reproduce", "PROFILE=smoke", "JOBS=2"], root, env, timeout=3000)
    smoke = root / "build/profile-smoke"
    (smoke / "reproduce.log").write_text(out)
    # The runs as this run left them (later tests retrain some): what other executors must reproduce.
    shutil.copytree(smoke / "data/runs", smoke / "reference-runs", dirs_exist_ok=True)
    # The small-budget run left the clone's committed results, lock and parameters alone.
    assert sh(["git", "status", "--porcelain", "--", "data", "paper", "dvc.lock", "params.yaml"], root, env) == committed
    return smoke, dict(env, AVLIB_ROOT=str(smoke))


