"""The ``paper/`` folder: figures, tables, videos and a README generated from the analysis outputs.

:func:`build_paper` copies the tables ``avlib analyze`` wrote (listed in ``tables/manifest.json``) into
``paper/tables``, draws the figures into ``paper/figures`` from its ``curves.csv``, and writes
``paper/README.md`` from those same files, so every number in it is a pipeline output.
:func:`avlib.video.write_video` (re-exported here) turns rendered frames of an evaluation rollout into a GIF or MP4.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd

from avlib import paths
from avlib.analysis.baselines import read_table
from avlib.analysis.config import substitute_of, titles_of
from avlib.analysis.figures import draw_from_settings
from avlib.analysis.pipeline import read_curves
from avlib.analysis.readme import render
from avlib.analysis.tables import fmt_budget, fmt_ci, fmt_converged, fmt_num, fmt_p
from avlib.io import atomic_open, write_text
from avlib.names import config_label, suite_title
from avlib.video import VIDEO_SUFFIXES, write_video
from avlib.wording import counted

__all__ = ["VIDEO_SUFFIXES", "build_paper", "readme_text", "write_video"]

def _copy(src: Path, dst: Path) -> None:
    with atomic_open(dst, "wb") as fh:
        fh.write(src.read_bytes())


def _read_manifest(analysis_dir: Path) -> dict:
    path = analysis_dir / "tables" / "manifest.json"
    if not path.exists():
        raise FileNotFoundError(f"{path}: missing; run `avlib analyze RUNS --out {analysis_dir}` first")
    return json.loads(path.read_text())


TRANSFER_DIR = paths.ROOT / "bench" / "transfer"
"""Where ``avlib bench transfer``'s committed results are (the README's sim-to-sim section reads them)."""


def build_paper(analysis_dir: str | Path, paper_dir: str | Path, analysis_stage: str = "analysis",
                paper_stage: str = "paper", transfer_dir: str | Path | None = TRANSFER_DIR) -> Path:
    """Write ``paper_dir``: tables copied from ``analysis_dir``, figures drawn from its curves, and the README.

    Write the evaluation videos into ``paper_dir/videos`` (:func:`write_video`) before calling this, so
    the README lists them.

    Args:
        analysis_dir: output folder of ``avlib analyze`` (holds ``curves.csv`` and ``tables/manifest.json``).
        paper_dir: the ``paper/`` folder.
        analysis_stage, paper_stage: DVC stage names credited in the README.
        transfer_dir: ``avlib bench transfer``'s output folder, summarized in the README (``None``: leave out).

    Returns:
        The README's path.
    """
    analysis_dir, paper_dir = Path(analysis_dir), Path(paper_dir)
    manifest = _read_manifest(analysis_dir)
    manifest["location"] = Path(os.path.relpath(analysis_dir.resolve(), paper_dir.resolve().parent)).as_posix()
    for table in manifest["tables"]:
        for name in table["files"]:
            _copy(analysis_dir / "tables" / name, paper_dir / "tables" / name)
    settings = manifest["settings"]
    figs = draw_from_settings(read_curves(analysis_dir), paper_dir / "figures", settings, read_table(analysis_dir))
    def shown(suite: str, config: str) -> str:
        return config_label(config, substitute_of(settings["substitutes"], settings["comparisons"], suite, config))
    figures = [{"name": f.spec.name, "paper_ref": f.spec.paper_ref, "title": f.spec.title,
                "plotted": [shown(f.spec.suite, c) for c in f.plotted],
                "missing": f.missing, "references": f.references,
                "files": [p.relative_to(paper_dir).as_posix() for p in f.files]} for f in figs]
    readme = paper_dir / "README.md"
    write_text(readme, readme_text(analysis_dir, paper_dir, manifest, figures, analysis_stage, paper_stage,
                                   None if transfer_dir is None else Path(transfer_dir)))
    return readme


def _headline(analysis_dir: Path, confidence: float, titles: dict[str, str]) -> list[str]:
    """One line per configuration (Table 1's PC, p-value and basis, final IQM with its CI, convergence), then
    one per suite with baselines (``titles``: the suites' display names)."""
    keys = ["suite", "config"]
    t1 = pd.read_csv(analysis_dir / "tables" / "table1.csv")
    iqm = pd.read_csv(analysis_dir / "tables" / "final_iqm.csv").set_index(keys)
    conv = pd.read_csv(analysis_dir / "tables" / "convergence.csv").set_index(keys)
    lines = []
    for _, row in t1.iterrows():
        key = (row["suite"], row["config"])
        q, c = iqm.loc[key], conv.loc[key]
        lines.append(f"- {suite_title(row['suite'], titles)} {row['algorithm']}-{row['network']}: "
                     f"PC {fmt_num(row['pearson_r'])} ({fmt_ci(row['pc_ci_low'], row['pc_ci_high'], confidence, 3)}, "
                     f"p {fmt_p(row['p_value'])}; paper: PC {fmt_num(row['paper_pc'])}, p {fmt_p(row['paper_p_value'])}"
                     f"{_inside(row['paper_in_ci'])}; {fmt_budget(row['trials'], row['episodes'], row['basis'])}); "
                     f"final IQM {fmt_num(q['iqm'], 1)} ({fmt_ci(q['ci_low'], q['ci_high'], confidence)}, "
                     f"{counted(q['runs'], 'run')}, last {counted(q['k'], 'episode')}); "
                     f"converged: {fmt_converged(c['episode'])} "
                     f"({int(c['runs_converged'])} of {counted(c['runs'], 'run')} on their own; bar {c['bar']:g})")
    return lines + _baseline_headline(analysis_dir, confidence)


def _inside(where: object) -> str:
    """``, inside the CI`` / ``, outside the CI`` for Table 1's ``paper_in_ci``; empty where it is not given."""
    return f", {where} the CI" if isinstance(where, str) and where else ""


def _baseline_headline(analysis_dir: Path, confidence: float) -> list[str]:
    """One line per suite with baselines: each baseline's mean return and its CI."""
    table = read_table(analysis_dir)
    if table is None:
        return []
    lines = []
    for suite, b in table.groupby("suite", sort=False):
        parts = [f"{r.baseline} {fmt_num(r.return_mean, 1)} ({fmt_ci(r.ci_low, r.ci_high, confidence)}, "
                 f"{int(r.episodes)} episodes)" for r in b.itertuples()]
        lines.append(f"- Baselines, {suite}: mean return {'; '.join(parts)}")
    return lines


def readme_text(analysis_dir: Path, paper_dir: Path, manifest: dict, figures: list[dict], analysis_stage: str,
                paper_stage: str, transfer_dir: Path | None = None) -> str:
    """The text of ``paper/README.md`` (see :func:`build_paper`)."""
    videos = sorted(p.relative_to(paper_dir).as_posix() for p in (paper_dir / "videos").glob("*")
                    if p.suffix.lower() in VIDEO_SUFFIXES) if (paper_dir / "videos").is_dir() else []
    settings = manifest["settings"]
    headline = _headline(analysis_dir, settings["confidence"],
                         titles_of(settings.get("suite_titles", {}), settings.get("comparisons", {})))
    return render(analysis_dir, manifest, figures, videos, headline, analysis_stage, paper_stage, transfer_dir)
