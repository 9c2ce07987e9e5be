"""Repository locations, resolved from this file so nothing depends on the working directory."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(os.environ.get("AVLIB_ROOT", Path(__file__).resolve().parents[1]))
"""The repository root (override with ``AVLIB_ROOT``, e.g. for a copy of the pipeline)."""
PARAMS = ROOT / "params.yaml"
DATA = ROOT / "data"
TRACES = DATA / "traces"
"""Recorded traces, one VISTA-format folder each (``dvc repro trace_prep``)."""
SYNTHETIC_TRACES = TRACES / "synthetic"
"""The traces the ``trace_prep`` stage records (a DVC output)."""
RAW_TRACES = TRACES / "raw"
"""Real traces dropped in by the user; validated and used as well."""
RUNS = DATA / "runs"
"""One folder per training run: ``<suite>/<algo>-<model>/trial<k>``."""
CHECKPOINTS = DATA / "checkpoints"
"""The pipeline's checkpoints, ``<suite>/<algo>-<model>/trial<k>/checkpoint.pt`` beside the run folders: working
state that lets an interrupted stage resume, never a stage output (a run folder holds only what is committed)."""
BENCH = ROOT / "bench"
RUN_VIDEO = "eval.mp4"
"""The evaluation video a configuration's trial slot 0 writes into its run folder (the paper stage copies it)."""
RUN_WEIGHTS = "policy.safetensors"
"""The final policy a finished run ships in its folder where it is small (:mod:`avlib.train.weights`)."""


def pipeline_checkpoint(run_dir: str | Path, root: str | Path = ROOT) -> Path:
    """Where the pipeline keeps the checkpoint of the run folder ``run_dir`` (which must lie under ``root``'s
    ``data/runs``; ``root`` defaults to :data:`ROOT`)."""
    root = Path(os.path.abspath(root))
    runs = root / RUNS.relative_to(ROOT)
    try:
        return root / CHECKPOINTS.relative_to(ROOT) / Path(os.path.abspath(run_dir)).relative_to(runs) / "checkpoint.pt"
    except ValueError:
        raise ValueError(f"{run_dir}: a pipeline run folder lies under {runs}") from None


def portable(path: str | Path) -> str:
    """``path`` as a run stores it: relative to :data:`ROOT` when it lies under it, else absolute.

    A relative ``path`` is taken from the working directory, as the user typed it. Checkpoints keep paths in
    this form, so a run folder copied to another checkout or machine still finds its inputs there.
    """
    absolute = Path(os.path.abspath(path))
    try:
        return str(absolute.relative_to(ROOT))
    except ValueError:
        return str(absolute)


def resolve(path: str | Path) -> Path:
    """The location of a path stored by :func:`portable`: relative paths are under :data:`ROOT`."""
    return ROOT / path
