"""Atomic output: a file is either complete or absent, never half written.

Write failures (a read-only folder, a full disk) raise :class:`OutputError`, one line naming the file and
what to do; the file being replaced is left as it was.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

_TMP_SUFFIX = ".tmp"
_TMP_NAME = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")
"""What :func:`tempfile.mkstemp` makes of ``atomic_open``'s prefix ``.<name>.`` and suffix (8 random characters)."""
_READ_ONLY = (errno.EROFS, errno.EACCES, errno.EPERM)
_FULL = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


class OutputError(ValueError):
    """An output could not be written; the message names the file or folder and what to do."""


def output_error(path: str | Path, exc: OSError) -> OutputError:
    """The one-line :class:`OutputError` for ``exc``, raised while writing ``path``."""
    path = Path(path)
    reason = os.strerror(exc.errno) if exc.errno else str(exc)
    if exc.errno in _READ_ONLY:
        advice = f"make {path.parent} writable or choose another output folder"
    elif exc.errno in _FULL:
        advice = f"free disk space and run again (the previous {path.name}, if any, is intact)"
    else:
        advice = f"check {path.parent} and run again (the previous {path.name}, if any, is intact)"
    return OutputError(f"{path}: cannot write ({reason}); {advice}")


def _umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it; put it straight back
    os.umask(mask)
    return mask


def new_file_mode() -> int:
    """The permissions ``open()`` gives a new file (0666 less the umask): for temporaries moved into place."""
    return 0o666 & ~_umask()


@contextlib.contextmanager
def atomic_open(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary sibling of ``path`` for writing and move it into place on success.

    The rename is atomic on POSIX, so readers (and a resumed run) see either the old or the new file.
    On an exception the temporary file is removed and ``path`` is untouched. The file gets the mode
    ``open()`` would give it (0666 less the umask), not :func:`tempfile.mkstemp`'s private 0600.

    Raises:
        OutputError: the folder cannot be written or the disk is full.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=_TMP_SUFFIX)
    except OSError as exc:
        raise output_error(path, exc) from None
    try:
        os.fchmod(fd, new_file_mode())
        with os.fdopen(fd, mode) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise output_error(path, exc) from None
        raise


def remove_temporaries(folder: str | Path) -> list[Path]:
    """Delete the temporary files :func:`atomic_open` left in ``folder`` when a writer was killed.

    Only call this while no other process writes to ``folder`` (e.g. holding the run folder's lock).

    Returns:
        The files removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = [p for p in folder.glob(f".*{_TMP_SUFFIX}") if _TMP_NAME.match(p.name) and p.is_file()]
    for p in removed:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return removed


def write_text(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_open(path, "w") as fh:
        fh.write(text)


def write_json(path: str | Path, data: Any) -> None:
    """Write ``data`` as indented JSON to ``path`` atomically."""
    write_text(path, json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")
