"""Record stages that finished outside ``dvc repro`` in ``dvc.lock``: ``dvc commit --force STAGE ...`` in one pass.

``dvc commit`` reads ``dvc.yaml`` and ``dvc.lock`` again, and rewrites the lock, for every stage it is given; with
this pipeline's 84 stages (a lock of ~200 kB, parsed by ruamel.yaml largely in Python) that is ~3-5 s a stage, ~5 min for
the 62 slots the smoke profile leaves unused. :func:`record` does the same work through DVC's own stage objects,
reading the pipeline once and writing the lock once, whatever the number of stages.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from pathlib import Path


class RecordError(Exception):
    """DVC could not record a stage (an output missing, a dependency unreadable, the repository locked)."""


def record(root: Path, names: list[str]) -> None:
    """Hash the dependencies and outputs of the stages ``names`` (of ``root/dvc.yaml``, e.g. ``train@exp0-1``) as
    they are now and write them to ``root``'s ``dvc.lock``, as ``dvc commit --force`` does (run cache included)."""
    if not names:
        return
    from dvc.exceptions import DvcException
    from dvc.repo import Repo, lock_repo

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
            stages[0].dvcfile.dump_stages(stages, update_pipeline=False)  # all of root/dvc.yaml: one lock file
    except DvcException as exc:
        raise RecordError(" ".join(str(exc).split())) from None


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
