"""One runner per project: ``avlib reproduce`` and ``avlib sweep`` hold ``.dvc/tmp/avlib-runner/train.lock``.

Two runners of one project would delete each other's run folders and train the same stage twice. The lock is the
run folders' own (:class:`avlib.train.lock.RunLock`, an ``flock`` the kernel drops however its holder dies), here
holding the runner's pid and command line, which the refusal names.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator
from pathlib import Path

from avlib.train.lock import RunFolderBusy, RunLock

FOLDER = Path(".dvc") / "tmp" / "avlib-runner"
"""Where the lock lies, under the project root (DVC's own scratch folder, never committed)."""


class ProjectBusy(ValueError):
    """Another live runner holds the project's lock; the message names its pid and command."""


class ProjectLock(RunLock):
    """The held runner lock of the project at ``root``; :meth:`release` (or process exit) frees it.

    Raises:
        ProjectBusy: another runner holds it.
        OutputError: the lock cannot be created.
    """

    def __init__(self, root: str | Path, command: str | None = None) -> None:
        self.command = command or " ".join(["avlib", *sys.argv[1:]])
        try:
            super().__init__(Path(root) / FOLDER)
        except RunFolderBusy:
            raise ProjectBusy(f"{root}: another runner is at work in this project ({self._holder()}); wait for it "
                              f"to end, or stop it with Ctrl-C (its trials keep their checkpoints) and run again"
                              ) from None

    def _stamp(self, fd: int) -> int:
        fd = super()._stamp(fd)  # our pid
        os.write(fd, f"{' '.join(self.command.split())}\n".encode())
        return fd

    def _holder(self) -> str:
        try:
            pid, _, command = self.path.read_text(errors="replace").partition("\n")
        except OSError:
            return "pid unknown"
        return f"pid {pid.strip() or 'unknown'}: {command.strip() or 'command unknown'}"


@contextlib.contextmanager
def held(root: str | Path, command: str | None = None) -> Iterator[None]:
    """Hold the project's runner lock for the block (``command`` defaults to this process's ``avlib`` command line).

    Raises:
        ProjectBusy: another runner holds it.
    """
    lock = ProjectLock(root, command)
    try:
        yield
    finally:
        lock.release()
