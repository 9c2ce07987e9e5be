"""Output folders: hidden temporary folders, their clean-up, and all-or-nothing swaps.

Everything avlib writes as a whole folder (a trace, the analysis outputs) is built in a hidden temporary
folder named ``.<name>.<pid>.<random>.tmp`` and moved into place when complete. A process that is killed
leaves that folder behind; :func:`sweep_temporaries` removes the ones whose process is gone, and
:func:`is_hidden` tells listings to skip them. A folder that cannot be written is reported by
:func:`avlib.io.output_error`, as for single files.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

TMP_SUFFIX = ".tmp"
"""Suffix of every temporary folder avlib creates."""


def is_hidden(path: Path) -> bool:
    """A hidden entry (``.name``) or a temporary folder (``*.tmp``): never a trace or an output."""
    return path.name.startswith(".") or path.name.endswith(TMP_SUFFIX)


def make_temporary(parent: Path, name: str) -> Path:
    """A new private folder ``parent/.<name>.<pid>.<random>.tmp``, after sweeping dead ones of ``name``."""
    parent.mkdir(parents=True, exist_ok=True)
    sweep_temporaries(parent, name)
    return Path(tempfile.mkdtemp(dir=parent, prefix=f".{name}.{os.getpid()}.", suffix=TMP_SUFFIX))


def sweep_temporaries(parent: Path, name: str) -> list[Path]:
    """Remove ``parent/.<name>.*.tmp`` folders left by killed processes (a live process's are kept)."""
    removed = []
    if not parent.is_dir():
        return removed
    for entry in parent.glob(f".{name}.*{TMP_SUFFIX}"):
        if entry.is_dir() and _abandoned(entry.name[len(name) + 2:]):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


def _abandoned(rest: str) -> bool:
    """Whether ``<pid>.<random>.tmp`` names a process that is gone (a name without a pid, from older avlib
    versions: yes; another name, e.g. the temporary folder of ``<name>.x``: no)."""
    match = re.fullmatch(r"(\d+)\.[^.]+\.tmp", rest)
    if match is None:
        return re.fullmatch(r"[a-z0-9_]+\.tmp", rest) is not None
    pid = int(match[1])
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def swap_in(tmp: Path, out: Path, names: Iterable[str]) -> None:
    """Replace the entries ``names`` of ``out`` by those of ``tmp`` (absent in ``tmp``: removed from ``out``).

    Each entry moves by rename, the old ones into ``tmp`` first; if a rename fails, the entries already
    moved go back, so ``out`` keeps either all old or all new entries. ``tmp`` is removed afterwards.
    """
    trash = tmp / f".old{TMP_SUFFIX}"
    trash.mkdir()
    moved: list[tuple[Path, Path]] = []
    try:
        for name in names:
            if (out / name).exists() or (out / name).is_symlink():
                os.replace(out / name, trash / name)
                moved.append((trash / name, out / name))
            if (tmp / name).exists():
                os.replace(tmp / name, out / name)
                moved.append((out / name, tmp / name))
    except BaseException:
        for src, dst in reversed(moved):
            with contextlib.suppress(OSError):
                os.replace(src, dst)
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
