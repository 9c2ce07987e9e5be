"""Record stages that finished outside ``dvc repro`` in ``dvc.lock``: ``dvc commit --force STAGE ...`` in one pass.

``dvc commit`` reads ``dvc.yaml`` and ``dvc.lock`` again, and rewrites the lock, for every stage it is given; with
this pipeline's 84 stages (a lock of ~200 kB, parsed by ruamel.yaml largely in Python) that is ~3-5 s a stage, ~5 min for
the 62 slots the smoke profile leaves unused. :func:`record` does the same work through DVC's own stage objects,
reading the pipeline once and writing the lock once, whatever the number of stages.

DVC's own writer (``Lockfile.dump_stages``) parses the whole lock with ruamel.yaml's round-trip loader, in Python, to
keep comments a DVC-written lock never has: ~5 s of this project's ~330 kB lock each time a stage is recorded, most
of what recording one costs. :func:`merged` does the same merge on the lock parsed by DVC's safe loader (C) and
writes the recorded entries with DVC's dumper, so the text is the same, byte for byte (tested against ``dvc commit
--force``).

The lock is written as every output is (:func:`avlib.io.atomic_open`): to a temporary file beside the lock, synced
and renamed over it, so a kill at any moment leaves the old lock or the new one, never a part.
A lock damaged otherwise (emptied, cut short, edited) is refused by :func:`check` in one line saying how to recover.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sqlite3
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
            text = lock.read_text(encoding="utf-8") if lock.exists() else EMPTY
            avio.write_text(lock, merged(text, stages))  # replaces the lock in one rename
    except DvcException as exc:
        raise RecordError(" ".join(str(exc).split())) from None
    except avio.OutputError as exc:
        raise RecordError(str(exc)) from None
    except OSError as exc:  # DVC's run cache (a full disk)
        raise RecordError(str(avio.output_error(lock, exc))) from None
    except sqlite3.Error as exc:  # DVC's state database (a full disk)
        raise RecordError(f"{lock}: not recorded, DVC's state database failed ({exc}); free disk space and run "
                          f"again ({NAME} is intact)") from None


def merged(text: str, stages: list) -> str:
    """The lock ``text`` with the entries of ``stages`` (DVC stage objects, saved) as ``Lockfile.dump_stages`` merges
    them: a recorded stage keeps its place, a new one goes last, ``schema`` heads a lock that had nothing. Only the
    new entries are dumped, into the text's place for each (:func:`_spliced`), when what that gives parses to the
    merged lock; otherwise the whole lock is dumped."""
    from dvc.stage.serialize import to_lockfile
    from dvc.utils.serialize import dumps_yaml, parse_yaml

    data = parse_yaml(text, NAME) or {"schema": "2.0"}
    entries: dict = {}
    for stage in stages:
        entries.update(to_lockfile(stage))
    data["stages"] = {**(data.get("stages") or {}), **entries}
    spliced = _spliced(text, {name: dumps_yaml({"stages": {name: entry}}) for name, entry in entries.items()})
    if spliced is not None and parse_yaml(spliced, NAME) == data:
        return spliced
    return dumps_yaml(data)


def _spliced(text: str, blocks: dict[str, str]) -> str | None:
    """``text`` with the ``stages`` entry of each of ``blocks`` (stage name -> ``stages:`` and that one entry, as
    DVC's dumper writes them) in place of the entry of that name, or after the last entry; None when ``text`` is not
    laid out as DVC writes a lock (``stages:`` last at the margin, each entry a key two spaces in)."""
    lines = text.splitlines(keepends=True)
    if "stages:\n" not in lines:
        return None
    first = lines.index("stages:\n") + 1
    head, body = lines[:first], lines[first:]
    if any(not line.startswith(" ") for line in body):
        return None  # something after the stages (a key at the margin): leave it to the whole dump
    starts = [i for i, line in enumerate(body) if line[2:3] not in (" ", "")]
    if body and starts[:1] != [0]:
        return None
    entries = {body[i]: body[i:j] for i, j in zip(starts, [*starts[1:], len(body)], strict=True)}
    for block in blocks.values():
        top, *entry = block.splitlines(keepends=True)
        if top != "stages:\n" or not entry:
            return None
        entries[entry[0]] = entry  # an entry of that name keeps its place; a new one goes last
    return "".join(head + [line for entry in entries.values() for line in entry])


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
