"""One writer per run folder: ``train.lock`` holds the owner's pid under an ``flock``.

The kernel drops an ``flock`` when its process dies however it dies, so a lock file left by a killed run
is stale by construction: the next run takes it over. The pid in the file is for the message only.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path

from avlib import io as avio

NAME = "train.lock"


class RunFolderBusy(ValueError):
    """Another live process holds the run folder's lock."""


class RunLock:
    """The held lock of one run folder; :meth:`release` (or process exit) frees it.

    Raises:
        RunFolderBusy: another live process holds it (the message names its pid).
        OutputError: the folder cannot be created or written.
    """

    def __init__(self, folder: str | Path) -> None:
        self.path = Path(folder) / NAME
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise avio.output_error(self.path, exc) from None
        self._fd: int | None = self._acquire()

    def _acquire(self) -> int:
        while True:
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            except OSError as exc:
                raise avio.output_error(self.path, exc) from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                owner = os.read(fd, 64).decode(errors="replace").strip() or "unknown"
                os.close(fd)
                raise RunFolderBusy(f"{self.path.parent}: another avlib train (pid {owner}) is writing this run folder; "
                                    f"wait for it to finish or choose another --out") from None
            if self._same_file(fd):
                return self._stamp(fd)
            os.close(fd)  # the previous owner removed the file between our open and flock: lock the new one

    def _stamp(self, fd: int) -> int:
        """Write our pid into the locked file."""
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()}\n".encode())
        except OSError as exc:
            os.close(fd)
            raise avio.output_error(self.path, exc) from None
        return fd

    def _same_file(self, fd: int) -> bool:
        try:
            return os.stat(self.path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            return False

    def release(self) -> None:
        """Remove the lock file and free the lock (idempotent)."""
        if getattr(self, "_fd", None) is None:  # also after a failed __init__
            return
        with contextlib.suppress(OSError):
            self.path.unlink()
        os.close(self._fd)
        self._fd = None

    def __del__(self) -> None:
        self.release()
