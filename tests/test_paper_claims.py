"""The paper's numbers in Table 1 and the verdicts on its claims, on synthetic runs with known answers."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest
from synthetic_runs import PAPER_LIKE, write_synthetic_runs

from avlib import config as avlib_config
from avlib.analysis import claims
from avlib.analysis.config import from_params
from avlib.analysis.paper import build_paper
from avlib.analysis.pipeline import analyze
from avlib.analysis.stats import Interval

FAST = replace(from_params(avlib_config.load(), bootstrap_reps=300)[0], substitutes={})
"""The shipped suites' bars and titles, few resamples; the synthetic runs stand for the paper's rows themselves (no
substitutes: their labels are tested on their own)."""
SEEDS = (0, 1, 2, 3)
HIGH, LOW = (5e-5, 140.0, 150.0), (5e-5, 20.0, 30.0)
"""(learning rate, start, end) of a configuration that clearly scores high, and of one that clearly scores low."""


def _claims(tmp_path: Path, configs: dict, seeds: tuple[int, ...] = SEEDS, noise: float = 10.0) -> pd.DataFrame:
    write_synthetic_runs(tmp_path / "runs", episodes=30, seeds=seeds, configs=configs, seed=3, noise=noise)
    return analyze(tmp_path / "runs", tmp_path / "out", FAST, figures=False).tables["claims"].set_index("part")


# --- the rule --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("low", "high", "above", "runs", "expected"), [
    (0.6, 0.9, True, 4, claims.SUPPORTED), (0.1, 0.4, True, 4, claims.NOT_SUPPORTED),
    (0.4, 0.7, True, 4, claims.OVERLAP), (0.5, 0.9, True, 4, claims.OVERLAP),  # touching the reference is not above it
    (0.1, 0.4, False, 4, claims.SUPPORTED), (0.6, 0.9, False, 4, claims.NOT_SUPPORTED),
    (0.6, 0.9, True, 2, claims.FEW_RUNS), (math.nan, math.nan, True, 4, claims.NOT_RUN),
])
def test_verdict_compares_the_interval_with_the_reference(low: float, high: float, above: bool, runs: int,
                                                          expected: str) -> None:
    assert claims.verdict(Interval((low + high) / 2, low, high), 0.5, above, runs) == expected


def test_a_claim_is_supported_only_when_every_part_is() -> None:
    s, n, o, r = claims.SUPPORTED, claims.NOT_SUPPORTED, claims.OVERLAP, claims.NOT_RUN
    assert claims.combine([s, s]) == s and claims.combine([s, o]) == o
    assert claims.combine([s, r]) == r and claims.combine([o, r]) == r and claims.combine([r, n]) == n
    assert claims.verdict(None, 0.5, True, 4) == r


# --- verdicts from runs ----------------------------------------------------------------------------------------

def test_a_clear_win_is_supported_and_missing_configurations_are_not_run(tmp_path: Path) -> None:
    table = _claims(tmp_path, {("vista", "ppo-cnn"): HIGH, ("vista", "reinforce-cnn"): LOW})
    part = table.loc["PPO-CNN above REINFORCE-CNN"]
    # the improvement table holds P(REINFORCE > PPO) (paper order); the claim reads it the other way round
    assert part.verdict == claims.SUPPORTED and part.value == 1.0 and part.ci_low > 0.5
    assert (part.x_trials, part.x_episodes, part.y_trials, part.y_episodes) == (4, 30, 4, 30)
    assert part.x_iqm > part.y_iqm
    missing = table.loc["A2C-CNN above REINFORCE-CNN"]
    assert missing.verdict == claims.NOT_RUN and missing.note == "no runs of vista/a2c-cnn"
    assert part.claim_verdict == claims.NOT_RUN  # half of claim (a) was not run
    assert set(table.loc[table.claim != "a", "verdict"]) == {claims.NOT_RUN}


def test_a_reversed_ranking_is_not_supported(tmp_path: Path) -> None:
    table = _claims(tmp_path, {("vista", "ppo-cnn"): LOW, ("vista", "reinforce-cnn"): HIGH,
                               ("vista", "a2c-cnn"): HIGH})
    assert table.loc["PPO-CNN above REINFORCE-CNN", "verdict"] == claims.NOT_SUPPORTED
    assert table.loc["A2C-CNN above REINFORCE-CNN", "value"] == pytest.approx(0.5, abs=0.3)
    assert table.loc["PPO-CNN above REINFORCE-CNN", "claim_verdict"] == claims.NOT_SUPPORTED


def test_equal_configurations_are_inconclusive(tmp_path: Path) -> None:
    same = (5e-5, 60.0, 80.0)
    table = _claims(tmp_path, {("vista", "ppo-cnn"): same, ("vista", "reinforce-cnn"): same, ("vista", "a2c-cnn"): same},
                    seeds=(0, 1, 2, 3, 4, 5), noise=20.0)
    for name in ("PPO-CNN above REINFORCE-CNN", "A2C-CNN above REINFORCE-CNN"):
        part = table.loc[name]
        assert part.verdict == claims.OVERLAP and part.ci_low < 0.5 < part.ci_high, name
    assert table.loc["PPO-CNN above REINFORCE-CNN", "claim_verdict"] == claims.OVERLAP


def test_two_runs_a_side_are_too_few(tmp_path: Path) -> None:
    table = _claims(tmp_path, {("vista", "ppo-cnn"): HIGH, ("vista", "reinforce-cnn"): LOW}, seeds=(0, 1))
    assert table.loc["PPO-CNN above REINFORCE-CNN", "verdict"] == claims.FEW_RUNS


@pytest.mark.parametrize(("curve", "expected"), [(LOW, claims.SUPPORTED), (HIGH, claims.NOT_SUPPORTED)])
def test_racecar_convergence_is_judged_against_its_bar(tmp_path: Path, curve: tuple, expected: str) -> None:
    part = _claims(tmp_path, {("racecar", "a2c-resnet50"): curve}).loc["A2C-ResNet50 below the convergence bar"]
    assert part.verdict == expected and part.reference == FAST.bar("racecar") and part.statistic == "final IQM"
    assert (part.value, part.ci_low, part.ci_high) == (part.x_iqm, part.x_iqm_low, part.x_iqm_high)


# --- Table 1 and the README ------------------------------------------------------------------------------------

PAPER = {"reinforce-cnn": (-0.111, 0.0788), "a2c-cnn": (0.298, 1.599e-06), "a2c-vit": (-0.059, 0.352),
         "ppo-cnn": (0.175, 0.006), "ppo-vit": (0.387, 2.468e-10)}
"""Paper Table 1 (VISTA), written out again here as the oracle."""


@pytest.fixture(scope="module")
def paper_like(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("paper_like")
    write_synthetic_runs(root / "runs", episodes=30, seeds=SEEDS, configs=PAPER_LIKE, seed=2)
    analyze(root / "runs", root / "out", FAST, figures=False)
    return root


def test_table1_shows_the_papers_numbers_in_their_rows(paper_like: Path) -> None:
    table = pd.read_csv(paper_like / "out" / "tables" / "table1.csv").set_index(["suite", "config"])
    for config, (pc, p) in PAPER.items():
        assert (table.loc[("vista", config), "paper_pc"], table.loc[("vista", config), "paper_p_value"]) == (pc, p)
    assert table.loc[("racecar", "a2c-resnet50"), ["paper_pc", "paper_p_value"]].isna().all()
    assert {"pearson_r", "p_value", "trials", "episodes", "basis"} <= set(table.columns)
    md = (paper_like / "out" / "tables" / "table1.md").read_text()
    assert "| PC (paper) | p-value (paper) |" in md
    row = next(line for line in md.splitlines() if line.startswith("| VISTA | PPO | AC-ViT | 5e-6 |"))
    inside = table.loc[("vista", "ppo-vit"), "paper_in_ci"]
    assert f"| 0.387 | 2.468e-10 | {inside} | 4 | 30 | 4 complete |" in row and inside in ("inside", "outside")
    assert "| Racecar | A2C | ResNet50 | 5e-5 |" in md and "| — | — | — | 4 | 30 | 4 complete |" in md
    assert "REINFORCE & CNN & 5e-5" in (tex := (paper_like / "out" / "tables" / "table1.tex").read_text())
    assert "-0.111 & 0.0788" in tex


def test_the_readme_states_the_rule_and_each_claims_verdict_and_budget(paper_like: Path) -> None:
    text = build_paper(paper_like / "out", paper_like / "paper").read_text()
    section = text[text.index("## Claims of the paper"):text.index("## Figures")]
    assert claims.RULE_TEXT in section
    table = pd.read_csv(paper_like / "out" / "tables" / "claims.csv")
    assert list(dict.fromkeys(table["claim"])) == ["a", "b", "c", "d"]
    for row in table.itertuples():
        assert f"({row.claim}) {row.claim_text}: {row.claim_verdict}." in section
        assert f"{row.part} (" in section and f"**{row.verdict}**" in section
    assert section.count("4 trials x 30 episodes, 4 complete") == 11  # both sides of 5 comparisons, and the bar's one
    assert "## Claims of the paper" not in text[text.index("## Tables"):]


def test_claim_lines_show_the_episodes_behind_each_side_of_incomplete_runs(tmp_path: Path) -> None:
    configs = {("vista", "ppo-cnn"): HIGH, ("vista", "reinforce-cnn"): LOW}
    write_synthetic_runs(tmp_path / "runs", episodes=30, seeds=SEEDS, configs=configs, seed=3)
    csv = tmp_path / "runs" / "vista" / "reinforce-cnn" / "seed0" / "episodes.csv"
    csv.write_text("".join(csv.read_text().splitlines(keepends=True)[:21]))  # header + 20 of 30 episodes
    analyze(tmp_path / "runs", tmp_path / "out", FAST, figures=False)
    text = build_paper(tmp_path / "out", tmp_path / "paper").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("  - PPO-CNN above REINFORCE-CNN"))
    assert "PPO-CNN: final IQM" in line and "4 trials x 30 episodes, 4 complete; last 20 episodes of 4 runs" in line
    assert "REINFORCE-CNN: final IQM" in line
    assert "4 trials x 20 episodes, common 20 of 30 (1 incomplete); last 20 episodes of 4 runs" in line
    assert "Note: the sides were analysed on different numbers of episodes (30 and 20)" in line
