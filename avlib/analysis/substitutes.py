"""Substitutes named in every table: beside each configuration, the network it stands in for.

A configuration that runs one of avlib's networks in place of another (``params.yaml: experiments[*].substitute_for``,
gathered in :attr:`avlib.analysis.config.AnalysisConfig.substitutes`) gets, in each analysis table, a column
``substitute_for`` (``x_substitute_for`` and ``y_substitute_for`` for the two sides of a comparison) holding that
network, empty for every other configuration; the Markdown and LaTeX renderings show the mark beside its name
(:func:`labelled`).
"""

from __future__ import annotations

import pandas as pd

from avlib.analysis.config import AnalysisConfig
from avlib.names import config_label

CONFIG_COLUMNS = {"config": "substitute_for", "x": "x_substitute_for", "y": "y_substitute_for"}
"""Each column that names a configuration, and the column beside it that names what it stands in for."""


def _text(value: object) -> str:
    return value if isinstance(value, str) else ""


def annotate(df: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """``df`` with the substitute column of each configuration column it has (one already there is kept)."""
    out = df.copy()
    for column, beside in CONFIG_COLUMNS.items():
        if column in out and "suite" in out and beside not in out:
            out[beside] = [cfg.substitute_of(str(suite), config) or "" if isinstance(config, str) else ""
                           for suite, config in zip(out["suite"], out[column], strict=True)]
    return out


def labelled(df: pd.DataFrame) -> pd.DataFrame:
    """A display copy of ``df``: each configuration's name with its mark when it is a substitute
    (``ppo-cnn (substitute for cnn_authors)``, :func:`avlib.names.config_label`)."""
    out = df.copy()
    for column, beside in CONFIG_COLUMNS.items():
        if column in out and beside in out:
            out[column] = [config_label(config, _text(sub) or None) if isinstance(config, str) else config
                           for config, sub in zip(out[column], out[beside], strict=True)]
    return out
