"""The band the learning-curve figures draw around the trial mean (``analysis.spread``), in words.

Shared by the figures (:mod:`avlib.plots`, the caption) and the paper README (:mod:`avlib.analysis.readme`),
which therefore need not import each other.
"""

SPREAD_TEXT = {"minmax": "min-max range over trials", "std": "mean ± 1 std over trials"}
"""Each ``analysis.spread`` choice and how captions and the README describe it."""
