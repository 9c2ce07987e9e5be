"""The ``paper/`` folder: figures, tables, videos and a README generated from the analysis outputs.

:func:`build_paper` copies the tables ``avlib analyze`` wrote (listed in ``tables/manifest.json``) into
``paper/tables``, draws the figures into ``paper/figures`` from its ``curves.csv``, and writes
``paper/README.md`` from those same files, so every number in it is a pipeline output.
:func:`write_video` turns rendered RGB frames of an evaluation rollout into a GIF or MP4.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from avlib.analysis.tables import fmt_num
from avlib.io import atomic_open, write_text

VIDEO_SUFFIXES = (".gif", ".mp4")


def _check_frames(frames: Sequence[np.ndarray], path: Path) -> np.ndarray:
    if len(frames) == 0:
        raise ValueError(f"{path}: no frames to write; render the rollout with render_mode='rgb_array'")
    stack = [np.asarray(f) for f in frames]
    first = stack[0].shape
    for i, f in enumerate(stack):
        if f.shape != first or f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"{path}: frame {i} has shape {f.shape}; every frame must be HxWx3 like frame 0 {first}")
    arr = np.stack(stack)
    if arr.dtype != np.uint8:
        if np.issubdtype(arr.dtype, np.floating) and arr.size and arr.max() <= 1.0:
            arr = arr * 255.0  # frames in [0, 1]
        arr = np.clip(np.rint(arr), 0, 255).astype(np.uint8)
    return arr


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: float = 30.0) -> Path:
    """Write RGB frames (HxWx3, uint8 or floats in [0, 1]) as a GIF or MP4, atomically.

    GIF goes through imageio (always available); MP4 through OpenCV's ``mp4v`` encoder.

    Args:
        frames: the frames of one rollout, in order.
        path: output file; its suffix (``.gif`` or ``.mp4``) picks the format.
        fps: playback rate (the simulators render at 30 Hz).

    Returns:
        ``path``.
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"{path}: video suffix must be one of {', '.join(VIDEO_SUFFIXES)}")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: {fps!r} must be a positive number")
    arr = _check_frames(frames, path)
    if path.suffix.lower() == ".gif":
        import imageio.v3 as iio

        data = iio.imwrite("<bytes>", arr, extension=".gif", duration=1000.0 / fps, loop=0)
        with atomic_open(path, "wb") as fh:
            fh.write(data)
        return path
    _write_mp4(arr, path, fps)
    return path


def _write_mp4(arr: np.ndarray, path: Path, fps: float) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".mp4")
    os.close(fd)
    try:
        writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (arr.shape[2], arr.shape[1]))
        if not writer.isOpened():
            raise ValueError(f"{path}: this OpenCV build cannot encode MP4; write a .gif instead")
        for frame in arr:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        writer.release()
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _copy(src: Path, dst: Path) -> None:
    with atomic_open(dst, "wb") as fh:
        fh.write(src.read_bytes())


def _read_manifest(analysis_dir: Path) -> dict:
    path = analysis_dir / "tables" / "manifest.json"
    if not path.exists():
        raise FileNotFoundError(f"{path}: missing; run `avlib analyze RUNS --out {analysis_dir}` first")
    return json.loads(path.read_text())


def build_paper(analysis_dir: str | Path, paper_dir: str | Path, analysis_stage: str = "analysis",
                paper_stage: str = "paper") -> Path:
    """Write ``paper_dir``: tables copied from ``analysis_dir``, figures drawn from its curves, and the README.

    Write the evaluation videos into ``paper_dir/videos`` (:func:`write_video`) before calling this, so
    the README lists them.

    Args:
        analysis_dir: output folder of ``avlib analyze`` (holds ``curves.csv`` and ``tables/manifest.json``).
        paper_dir: the ``paper/`` folder.
        analysis_stage, paper_stage: DVC stage names credited in the README.

    Returns:
        The README's path.
    """
    from avlib import plots
    from avlib.analysis.baselines import read_table
    from avlib.analysis.pipeline import read_curves

    analysis_dir, paper_dir = Path(analysis_dir), Path(paper_dir)
    manifest = _read_manifest(analysis_dir)
    manifest["location"] = Path(os.path.relpath(analysis_dir.resolve(), paper_dir.resolve().parent)).as_posix()
    for table in manifest["tables"]:
        for name in table["files"]:
            _copy(analysis_dir / "tables" / name, paper_dir / "tables" / name)
    settings = manifest["settings"]
    figs = plots.plot_paper_figures(read_curves(analysis_dir), paper_dir / "figures", window=settings["rolling_window"],
                                    bars=settings["convergence_bar"], spread=settings["spread"],
                                    baselines=read_table(analysis_dir))
    figures = [{"name": f.spec.name, "paper_ref": f.spec.paper_ref, "title": f.spec.title, "plotted": f.plotted,
                "missing": f.missing, "references": f.references,
                "files": [p.relative_to(paper_dir).as_posix() for p in f.files]} for f in figs]
    readme = paper_dir / "README.md"
    write_text(readme, readme_text(analysis_dir, paper_dir, manifest, figures, analysis_stage, paper_stage))
    return readme


def _headline(analysis_dir: Path) -> list[str]:
    """One line per configuration (Table 1's PC, p-value and basis, final IQM with its CI, convergence), then
    one per suite with baselines."""
    from avlib.analysis.summary import SUITE_NAMES, display
    from avlib.analysis.tables import fmt_episode, fmt_p

    keys = ["suite", "config"]
    t1 = pd.read_csv(analysis_dir / "tables" / "table1.csv")
    iqm = pd.read_csv(analysis_dir / "tables" / "final_iqm.csv").set_index(keys)
    conv = pd.read_csv(analysis_dir / "tables" / "convergence.csv").set_index(keys)
    lines = []
    for _, row in t1.iterrows():
        key = (row["suite"], row["config"])
        q, c = iqm.loc[key], conv.loc[key]
        ep = fmt_episode(c["episode"])
        lines.append(f"- {display(row['suite'], SUITE_NAMES)} {row['algorithm']}-{row['network']}: "
                     f"PC {fmt_num(row['pearson_r'])} (p {fmt_p(row['p_value'])}; {int(row['trials'])} trials x "
                     f"{int(row['episodes'])} episodes, {row['basis']}); final IQM {fmt_num(q['iqm'], 1)} "
                     f"(95% CI {fmt_num(q['ci_low'], 1)} to {fmt_num(q['ci_high'], 1)}, {int(q['runs'])} runs, "
                     f"last {int(q['k'])} episodes); converged: {ep if ep == 'never' else 'from episode ' + ep} "
                     f"({int(c['runs_converged'])} of {int(c['runs'])} runs on their own; bar {c['bar']:g})")
    return lines + _baseline_headline(analysis_dir)


def _baseline_headline(analysis_dir: Path) -> list[str]:
    """One line per suite with baselines: each baseline's mean return and its CI."""
    from avlib.analysis.baselines import read_table

    table = read_table(analysis_dir)
    if table is None:
        return []
    lines = []
    for suite, b in table.groupby("suite", sort=False):
        parts = [f"{r.baseline} {fmt_num(r.return_mean, 1)} (95% CI {fmt_num(r.ci_low, 1)} to {fmt_num(r.ci_high, 1)}, "
                 f"{int(r.episodes)} episodes)" for r in b.itertuples()]
        lines.append(f"- Baselines, {suite}: mean return {'; '.join(parts)}")
    return lines


def readme_text(analysis_dir: Path, paper_dir: Path, manifest: dict, figures: list[dict], analysis_stage: str,
                paper_stage: str) -> str:
    """The text of ``paper/README.md`` (see :func:`build_paper`)."""
    from avlib.analysis.readme import render

    videos = sorted(p.relative_to(paper_dir).as_posix() for p in (paper_dir / "videos").glob("*")
                    if p.suffix.lower() in VIDEO_SUFFIXES) if (paper_dir / "videos").is_dir() else []
    return render(analysis_dir, manifest, figures, videos, _headline(analysis_dir), analysis_stage, paper_stage)
