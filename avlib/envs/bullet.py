"""PyBullet without its start-up chatter, for every avlib module that imports it or opens a client.

``import pybullet`` prints ``pybullet build time: ...`` and the first DIRECT connection prints ``argv[0]=``,
both from C straight to file descriptors 1 and 2, so ``contextlib.redirect_stdout`` cannot stop them and
they land in notebook cells and stage logs. :func:`quiet` catches the descriptors themselves around those
two calls only, drops the known lines and passes anything else on to ``sys.stderr``, so real errors stay
visible. Import PyBullet from here (``from avlib.envs.bullet import pybullet as p``).
"""

from __future__ import annotations

import ctypes
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

CHATTER = re.compile(r"pybullet build time: .*|argv\[\d+\]=.*")
"""The lines PyBullet prints on import and connection; anything else caught by :func:`quiet` is shown."""


def _flush_c_stdio() -> None:
    """Write out C's stdio buffers (printf to a pipe is buffered), so nothing leaks after the descriptors return."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library to reach (e.g. Windows): its writes are unbuffered
        pass


@contextmanager
def quiet() -> Iterator[None]:
    """Catch file descriptors 1 and 2 (C-level writes included) for the block; re-show all but :data:`CHATTER`."""
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            stream.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile() as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            yield
        finally:
            _flush_c_stdio()
            for fd, copy in zip((1, 2), saved, strict=True):
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            rest = [line for line in sink.read().decode(errors="replace").splitlines()
                    if not CHATTER.fullmatch(line.strip())]
            if rest and sys.stderr is not None:
                print("\n".join(rest), file=sys.stderr, flush=True)


with quiet():
    import pybullet  # noqa: E402


def connect_direct() -> int:
    """A new headless (DIRECT) physics client id, opened quietly."""
    with quiet():
        return pybullet.connect(pybullet.DIRECT)


def direct_client() -> Any:
    """A new headless ``pybullet_utils.bullet_client.BulletClient``, opened quietly."""
    from pybullet_utils import bullet_client

    with quiet():
        return bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
