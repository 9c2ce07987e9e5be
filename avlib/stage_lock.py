"""One writer per training stage: the runner registers each stage it runs in DVC's own lock of outputs.

``dvc repro`` enters every stage it runs, before it removes the stage's outputs, in ``.dvc/tmp/rwlock`` and refuses
a stage whose outputs another live process has entered. :func:`held` enters the stages ``avlib reproduce`` and
``avlib sweep`` run in the same way, so the runner and ``dvc repro`` never overlap on a stage, whichever starts
first: the runner refuses a stage ``dvc repro`` is running in one line, and ``dvc repro`` a stage the runner is
running with DVC's message naming the runner's pid and command. An entry of a process that died is dropped by
the next one to look (DVC checks that each pid lives).
"""

from __future__ import annotations

import contextlib
import os
import re
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

_EDIT = threading.Lock()
"""The runner's threads take turns with DVC's lock file (its own guard is a lock file per process)."""


class StageBusy(ValueError):
    """Another live process (``dvc repro``) is writing a stage's outputs; the message names it."""


@contextlib.contextmanager
def held(root: str | Path, outs: list[Path]) -> Iterator[None]:
    """Enter ``outs`` (a stage's outputs under ``root``) as being written by this process for the block.

    The entry is DVC's (this process's pid and command line, as ``dvc.lock`` recording from this process expects).

    Raises:
        StageBusy: another live process is writing or reading one of them.
    """
    from dvc.fs import localfs
    from dvc.lock import LockError
    from dvc.rwlock import rwlock

    tmp = Path(root) / ".dvc" / "tmp"
    tmp.mkdir(parents=True, exist_ok=True)
    entry = rwlock(str(tmp), localfs, " ".join(sys.argv), [], [os.path.abspath(p) for p in outs], False)
    with _EDIT:
        try:
            entry.__enter__()
        except LockError as exc:
            raise StageBusy(f"{', '.join(map(str, outs))}: another process is running this stage "
                            f"({holders(exc) or exc}); "
                            f"wait for it to end and run again") from None
    try:
        yield
    finally:
        with _EDIT:
            entry.__exit__(None, None, None)


def holders(refusal: Exception) -> str:
    """The processes DVC's lock refusal (``dvc.lock.LockError``) names, as ``pid N: command; ...`` (empty when it
    names none)."""
    return "; ".join(f"pid {pid}: {cmd.strip()}" for pid, cmd in re.findall(r"\(PID (\d+)\): (.*)", str(refusal)))
