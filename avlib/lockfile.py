"""Record stages that finished outside ``dvc repro`` in ``dvc.lock``: ``dvc commit --force STAGE ...`` in one pass.

``dvc commit`` reads ``dvc.yaml`` and ``dvc.lock`` again, and rewrites the lock, for every stage it is given; with
this pipeline's 84 stages (a lock of ~200 kB, parsed by ruamel.yaml largely in Python) that is ~3-5 s a stage, ~5 min for
the 62 slots the smoke profile leaves unused. :func:`record` does the same work through DVC's own stage objects,
reading the pipeline once and writing the lock once, whatever the number of stages.

The lock is written as every output is (:func:`avlib.io.atomic_open`): DVC edits a draft copy, which is written to
a temporary file beside the lock, synced and renamed over it, so a kill at any moment leaves the old lock or the new
one, never a part.
A lock damaged otherwise (emptied, cut short, edited) is refused by :func:`check` in one line saying how to recover.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sqlite3
import tempfile
from collections.abc import Iterator
from pathlib import Path

from avlib import io as avio

NAME = "dvc.lock"
RECOVER = ("restore the committed one with `git checkout dvc.lock`, then run `avlib reproduce` (it reruns what the "
           "restored lock does not record; an interrupted training stage resumes from its checkpoint)")
"""How to recover from a damaged ``dvc.lock``."""
EMPTY = "schema: '2.0'\n"
"""What a lock holds before its first stage (DVC writes the same header when it creates one)."""


class RecordError(Exception):
    """DVC could not record a stage (an output missing, a dependency unreadable, the repository locked)."""


class DamagedLock(RecordError, ValueError):
    """``dvc.lock`` is empty, cut short, unparsable or unreadable; the message says how to recover."""


def check(root: Path) -> None:
    """Refuse a damaged ``root/dvc.lock`` in one line (none at all is a project nothing was recorded in yet).

    Raises:
        DamagedLock: it cannot be read, is empty, is not YAML, or is not what DVC writes.
    """
    import yaml
    from dvc.schema import COMPILED_LOCKFILE_SCHEMA
    from voluptuous import Invalid

    path = Path(root) / NAME
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return
    except (OSError, UnicodeDecodeError) as exc:
        reason = os.strerror(exc.errno) if isinstance(exc, OSError) and exc.errno else "not UTF-8 text"
        raise DamagedLock(f"{path}: cannot be read ({reason}); make it readable, or {RECOVER}") from None
    if not text.strip():
        raise DamagedLock(f"{path}: is empty ({len(text.encode())} bytes; a write cut short?); {RECOVER}")
    try:
        data = yaml.load(text, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        COMPILED_LOCKFILE_SCHEMA(data)
    except (yaml.YAMLError, RecursionError) as exc:  # RecursionError: nested thousands of levels deep
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}: " if mark is not None else ""
        raise DamagedLock(f"{path}: {where}not valid YAML (cut short?); {RECOVER}") from None
    except Invalid as exc:
        raise DamagedLock(f"{path}: not a DVC lock file ({' '.join(str(exc).split())[:120]}); {RECOVER}") from None


def record(root: Path, names: list[str]) -> None:
    """Hash the dependencies and outputs of the stages ``names`` (of ``root/dvc.yaml``, e.g. ``train@exp0-1``) as
    they are now and write them to ``root``'s ``dvc.lock``, as ``dvc commit --force`` does (run cache included)."""
    if not names:
        return
    from dvc.dvcfile import Lockfile
    from dvc.exceptions import DvcException
    from dvc.repo import Repo, lock_repo

    lock = Path(root) / NAME
    check(root)
    if lock.exists() and (not lock.stat().st_mode & 0o222 or not os.access(lock, os.W_OK)):  # root too
        raise RecordError(f"{lock}: is read-only; make it writable (chmod u+w {lock}) and run again")
    try:
        with _quiet(), Repo(str(root)) as repo, lock_repo(repo):
            pipeline = (root / "dvc.yaml").resolve()  # names as in dvc.yaml (addressing is relative to the cwd)
            by_name = {stage.name: stage for stage in repo.index.stages
                       if Path(stage.dvcfile.path).resolve() == pipeline}
            unknown = [name for name in names if name not in by_name]
            if unknown:
                raise RecordError(f"no such stage in {root / 'dvc.yaml'}: {', '.join(unknown)}")
            stages = [by_name[name] for name in names]
            for stage in stages:
                stage.save()
                stage.commit()
            with tempfile.TemporaryDirectory(dir=repo.tmp_dir) as scratch:  # DVC edits a copy of the lock ...
                draft = Path(scratch) / NAME
                draft.write_text(lock.read_text(encoding="utf-8") if lock.exists() else EMPTY, encoding="utf-8")
                Lockfile(repo, str(draft)).dump_stages(stages)
                avio.write_text(lock, draft.read_text(encoding="utf-8"))  # ... which replaces it in one rename
    except DvcException as exc:
        raise RecordError(" ".join(str(exc).split())) from None
    except avio.OutputError as exc:
        raise RecordError(str(exc)) from None
    except OSError as exc:  # the draft (a full disk), or DVC's run cache
        raise RecordError(str(avio.output_error(lock, exc))) from None
    except sqlite3.Error as exc:  # DVC's state database (a full disk)
        raise RecordError(f"{lock}: not recorded, DVC's state database failed ({exc}); free disk space and run "
                          f"again ({NAME} is intact)") from None


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """DVC's errors only, as ``dvc commit --quiet`` (no "Updating lock file", no warning per empty module)."""
    log = logging.getLogger("dvc")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        yield
    finally:
        log.setLevel(level)
