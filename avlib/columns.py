"""Columns of the CSV files one part of avlib writes and another reads, declared once for both."""

from __future__ import annotations

BASELINE_COLUMNS = ("suite", "env_id", "reward", "baseline", "episode", "seed", "return", "steps", "completion",
                    "distance_m", "terminal")
"""Columns of a baselines CSV (``data/baselines/<suite>.csv``, one row per evaluation episode): written by
:mod:`avlib.baselines`, read by :mod:`avlib.analysis.baselines`."""

TRANSFER_FILES = {"episodes": "episodes.csv", "settings": "settings.json", "summary": "summary.csv", "table": "summary.md",
                  "figure": "returns"}
"""The files of ``avlib bench transfer``'s output folder (``figure``: the stem of its PNG and PDF): written by
:mod:`avlib.bench.transfer`, read by :mod:`avlib.analysis.readme`."""
REAL_SIMULATOR = "vista"
"""``simulator`` of the real-VISTA rows of ``bench transfer``'s ``episodes.csv`` (avlib's are ``avlib``)."""
