"""Stage ``paper``: ``paper/`` (figures, tables, videos and the README) from the analysis and the runs."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from avlib import paths
from avlib.analysis.paper import build_paper
from avlib.io import atomic_open

if TYPE_CHECKING:
    from avlib.config import Params


@dataclass
class PaperOutputs:
    """What the ``paper`` stage wrote."""

    readme: Path
    figures: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)


def copy_videos(params: Params, runs_dir: Path, out_dir: Path) -> list[Path]:
    """``<suite>-<config>.mp4`` in ``out_dir``: each configuration's evaluation video, from its trial slot 0."""
    videos = []
    for exp in params.all_experiments():
        src = runs_dir / exp.suite / exp.name / "trial0" / paths.RUN_VIDEO
        if src.is_file():
            dst = out_dir / f"{exp.suite}-{exp.name}.mp4"
            with atomic_open(dst, "wb") as fh:
                fh.write(src.read_bytes())
            videos.append(dst)
    return videos


def make_paper(params: Params, runs_dir: str | Path, analysis_dir: str | Path, out_dir: str | Path) -> PaperOutputs:
    """Each configuration's evaluation video (recorded by its training stage), then figures, tables and the README."""
    out = Path(out_dir)
    videos = copy_videos(params, Path(runs_dir), out / "videos")
    readme = build_paper(analysis_dir, out)
    return PaperOutputs(readme, sorted((out / "figures").glob("*.png")), videos)
