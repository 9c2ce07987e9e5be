"""Stage ``analysis``: Table 1 and the statistics beyond the paper, from every run."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from avlib.analysis.config import from_params
from avlib.analysis.pipeline import analyze

if TYPE_CHECKING:
    from avlib.config import Params


@dataclass
class AnalysisView:
    """The analysis stage's result, as the notebook shows it."""

    table1: pd.DataFrame
    iqm: pd.DataFrame
    final: pd.DataFrame
    notes: list[str]


def make_analysis(params: Params, runs_dir: str | Path, out_dir: str | Path,
                  baselines_dir: str | Path | None = None) -> AnalysisView:
    """Table 1 and the statistics beyond it, from every run under ``runs_dir``.

    ``baselines_dir`` (``data/baselines``) adds the baseline policies' returns; ``None`` leaves them out.
    """
    cfg, lrs = from_params(params)
    result = analyze(runs_dir, out_dir, cfg, lrs=lrs, figures=False,  # the paper stage draws the figures
                     baselines_dir=baselines_dir)
    return AnalysisView(result.tables["table1"], result.tables["final_iqm"], result.final, result.notes)
