"""Another profile of ``params.yaml`` run in a copy of the project (``build/profile-<name>/``), so a small-budget run
never replaces the committed paper-budget results."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

from avlib import config
from avlib.runner import child_env


def profile_copy(root: Path, profile: str) -> Path:
    """``build/profile-<profile>/``: the project's source (tracked and untracked-but-not-ignored files, no
    ``data/`` or ``paper/``) with ``params.yaml`` set to ``profile``, as a git repository DVC can run in.

    Its outputs persist between calls; sources are refreshed each time.
    """
    copy = root / "build" / f"profile-{profile}"
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root, capture_output=True,
                            check=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        src = root / name
        if not src.is_file() or name.split("/", 1)[0] in ("data", "paper") or name == "dvc.lock":
            continue
        dst = copy / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            shutil.copy2(src, dst)
    params = copy / "params.yaml"
    text, count = re.subn(r"(?m)^profile: *\S+", f"profile: {profile}", params.read_text())
    if not count:
        raise ValueError(f"{root / 'params.yaml'}: has no top-level 'profile:' line to set")
    params.write_text(text)
    if not (copy / ".git").exists():
        git = ["git", "-c", "user.name=avlib", "-c", "user.email=avlib@localhost"]
        for cmd in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", f"profile {profile}"]):
            subprocess.run([*git, *cmd], cwd=copy, check=True, capture_output=True)
    return copy



def run_in_profile_copy(root: Path, profile: str | None, argv: list[str]) -> int | None:
    """If ``profile`` is not ``root``'s own, run ``avlib ARGV`` in its copy (:func:`profile_copy`) and return the
    exit status; else ``None`` (the caller goes on here)."""
    if not profile or profile == config.load(root / "params.yaml").profile:
        return None
    config.load(root / "params.yaml", profile=profile)  # an unknown profile: one line, before anything is copied
    copy = profile_copy(root, profile)
    print(f"profile {profile}: running in {copy.relative_to(root)} (a copy of the project; its tables and "
          f"figures go to {copy.relative_to(root)}/paper)", flush=True)
    return subprocess.run([sys.executable, "-m", "avlib", *argv], cwd=copy, env=child_env(copy, 1)).returncode
