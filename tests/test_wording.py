"""Counts in words: one trial, not one trials, in every table, figure legend and line of ``paper/README.md``."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from avlib.analysis.tables import fmt_budget
from avlib.wording import counted


@pytest.mark.parametrize(("value", "text"), [(1, "1 trial"), (np.int64(1), "1 trial"), (1.0, "1 trial"),
                                             (0, "0 trials"), (4, "4 trials"), (np.int64(250), "250 trials")])
def test_a_count_is_plural_unless_it_is_one(value: object, text: str) -> None:
    assert counted(value, "trial") == text


@pytest.mark.parametrize("missing", [None, math.nan, pd.NA])
def test_a_missing_count_is_a_dash(missing: object) -> None:
    assert counted(missing, "run") == "— runs"


def test_the_budget_of_a_single_trial_reads_as_one() -> None:
    assert fmt_budget(1, 250, "1 complete") == "1 trial x 250 episodes, 1 complete"
    assert fmt_budget(4, 30, "4 complete") == "4 trials x 30 episodes, 4 complete"
