"""environment.lock pins every distribution installed in the environment, and only pinned lines."""

from __future__ import annotations

import importlib.metadata as md
import re

from avlib import paths

LOCKS = [paths.ROOT / "environment.lock", paths.ROOT / "environment-vista.lock", paths.ROOT / "environment-ray.lock"]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([A-Za-z0-9.+!_-]+)$")


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _pins(path, comments: bool = False) -> dict[str, str]:
    """``name -> version`` of a lock file; ``comments`` allows ``#`` and blank lines (the optional extras' lock)."""
    pins = {}
    for number, line in enumerate(path.read_text().splitlines(), 1):
        if comments and (not line.strip() or line.lstrip().startswith("#")):
            continue
        match = PIN.match(line.strip())
        assert match, f"{path.name}:{number}: {line!r} is not a 'name==version' pin"
        pins[_canonical(match[1])] = match[2]
    return pins


def test_lock_has_only_pinned_lines() -> None:
    pins = _pins(LOCKS[0])
    assert pins["torch"] == "2.14.1" and pins["torchvision"] == "0.29.1"
    for required in ("gymnasium", "pybullet", "opencv-python-headless", "jupyterlab", "papermill", "matplotlib",
                     "scipy", "pandas", "dvc", "pytest", "ruff", "shapely", "tqdm"):
        assert required in pins, f"environment.lock lacks {required}"


def test_every_installed_distribution_is_pinned_at_its_version() -> None:
    pins: dict[str, str] = {}
    for lock in LOCKS:
        if lock.exists():
            pins.update(_pins(lock, comments=lock != LOCKS[0]))
    installed = {_canonical(d.metadata["Name"]): d.version for d in md.distributions()}
    installed.pop("avlib", None)
    missing = {n: v for n, v in installed.items() if n not in pins}
    assert not missing, f"installed but not in environment.lock: {missing}"
    wrong = {n: (v, pins[n]) for n, v in installed.items() if pins[n] != v}
    assert not wrong, f"installed version differs from environment.lock (installed, pinned): {wrong}"
