"""Table 1 as the paper's rows: networks mapped to the paper's, substitutes labelled, PC with a bootstrap CI over
trials, the paper's VISTA figures on the authors' 10-row window, and the paper README with and without runs of the
``vista`` suite (synthetic runs in the authors' row counts, and the committed ``vista_text`` runs)."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps
from synthetic_runs import write_synthetic_runs

from avlib import config as avlib_config
from avlib import paths, plots
from avlib.analysis import figures, published, stats, trend
from avlib.analysis.config import from_params
from avlib.analysis.paper import build_paper
from avlib.analysis.pipeline import analyze
from avlib.analysis.summary import paper_in_ci

FAST, LRS = from_params(avlib_config.load(), bootstrap_reps=300)
"""The shipped suites: bars, titles and the ``vista`` suite's substitutes (ppo-cnn, a2c-vit, ppo-vit)."""
AUTHORS_ROWS = {("vista", "reinforce-cnn_authors"): (250, (5e-5, 20.0, 40.0)),
                ("vista", "a2c-cnn_authors"): (250, (5e-5, 40.0, 160.0)),
                ("vista", "ppo-cnn"): (249, (5e-5, 100.0, 150.0)),  # PPO: episode 0 not logged
                ("vista", "a2c-vit"): (250, (5e-6, 40.0, 45.0)),
                ("vista", "ppo-vit"): (249, (5e-6, 30.0, 110.0))}
"""The ``vista`` suite's configurations with the authors' row counts, and made-up curves."""


# --- the paper's rows by paper network ---------------------------------------------------------------------------

def test_each_network_takes_the_rows_of_the_paper_network_it_stands_for() -> None:
    assert published.paper_table1("vista", "a2c", "cnn_authors") == (0.298, 1.599e-06)
    assert published.paper_table1("vista", "a2c", "cnn") == (0.298, 1.599e-06)
    assert published.paper_table1("vista", "ppo", "vit_authors") == published.paper_table1("vista", "ppo", "vit")
    assert published.paper_table1("vista_text", "reinforce", "cnn") == (-0.111, 0.0788)  # the same experiment
    assert all(math.isnan(v) for v in published.paper_table1("vista_well_posed", "a2c", "cnn"))
    assert all(math.isnan(v) for v in published.paper_table1("racecar", "a2c", "resnet50"))


def test_a_paper_row_resolves_to_the_suites_configuration_of_that_network_exact_name_first() -> None:
    vista = ["reinforce-cnn_authors", "a2c-cnn_authors", "ppo-cnn", "a2c-vit", "ppo-vit"]
    assert [published.resolve_config(c, vista) for c in ("reinforce-cnn", "a2c-cnn", "ppo-cnn", "ppo-vit")] == \
        ["reinforce-cnn_authors", "a2c-cnn_authors", "ppo-cnn", "ppo-vit"]
    assert published.resolve_config("ppo-cnn", ["ppo-cnn_authors", "ppo-cnn"]) == "ppo-cnn"
    assert published.resolve_config("ppo-cnn", ["ppo-cnn_authors"]) == "ppo-cnn_authors"
    assert published.resolve_config("a2c-cnn", ["a2c-vit_authors", "ppo-cnn_authors"]) is None


# --- PC's bootstrap CI over trials -------------------------------------------------------------------------------

def test_pc_ci_over_two_trials_spans_exactly_the_r_of_every_resample() -> None:
    rng = np.random.default_rng(4)
    curves = np.stack([np.arange(50.0) + rng.normal(0, 30, 50), -np.arange(50.0) + rng.normal(0, 30, 50)])
    r = {k: sps.pearsonr(np.arange(50), curves[list(k)].mean(axis=0)).statistic
         for k in itertools.product((0, 1), repeat=2)}  # the 4 equally likely resamples
    ci = stats.pearson_trend_ci(curves, reps=4000, seed=1)
    assert ci.value == pytest.approx(r[(0, 1)])  # r of the mean of all trials
    assert (ci.low, ci.high) == (pytest.approx(min(r.values())), pytest.approx(max(r.values())))  # 25 % mass at each end


def test_pc_ci_collapses_for_identical_trials_and_is_nan_for_flat_ones() -> None:
    line = np.linspace(0.0, 10.0, 30) + np.sin(np.arange(30.0))
    ci = stats.pearson_trend_ci(np.stack([line] * 4), reps=500)
    assert ci.low == pytest.approx(ci.value) and ci.high == pytest.approx(ci.value)
    assert ci.value == pytest.approx(stats.pearson_trend(line)[0])
    flat = stats.pearson_trend_ci(np.zeros((4, 30)), reps=200)
    assert all(math.isnan(v) for v in (flat.value, flat.low, flat.high))
    x = np.arange(30.0) * 3 + 7  # the episode numbers: r is the same for any equally spaced rows
    assert stats.pearson_trend_ci(np.stack([line, line[::-1]]), x, reps=300, seed=2) == \
        stats.pearson_trend_ci(np.stack([line, line[::-1]]), reps=300, seed=2)


def test_the_papers_pc_is_marked_inside_or_outside_the_ci() -> None:
    assert paper_in_ci(0.298, 0.1, 0.3) == "inside" and paper_in_ci(0.298, 0.3, 0.5) == "outside"
    assert paper_in_ci(0.1, 0.1, 0.2) == "inside"  # the bounds belong to the interval
    assert paper_in_ci(math.nan, 0.1, 0.2) == "" and paper_in_ci(0.1, math.nan, math.nan) == ""


# --- the vista suite with complete runs in the authors' row counts ---------------------------------------------------

@pytest.fixture(scope="module")
def authors_runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("authors_rows")
    for k, (key, (rows, curve)) in enumerate(AUTHORS_ROWS.items()):
        write_synthetic_runs(root / "runs", episodes=rows, configs={key: curve}, seed=10 + k)
    analyze(root / "runs", root / "out", FAST, lrs=LRS, figures=False)
    build_paper(root / "out", root / "paper", transfer_dir=None)
    return root


def test_table1_of_the_vista_suite_has_the_papers_rows_ci_and_substitutes(authors_runs: Path) -> None:
    table = pd.read_csv(authors_runs / "out" / "tables" / "table1.csv", keep_default_na=False, na_values=[""])
    table = table.set_index("config")
    assert list(table.index) == ["reinforce-cnn_authors", "a2c-cnn_authors", "a2c-vit", "ppo-cnn", "ppo-vit"]
    assert (table.loc["a2c-cnn_authors", "paper_pc"], table.loc["reinforce-cnn_authors", "paper_pc"]) == (0.298, -0.111)
    assert table.loc[["ppo-cnn", "ppo-vit"], "episodes"].tolist() == [249, 249]
    assert table.loc["a2c-cnn_authors", "episodes"] == 250
    for row in table.itertuples():  # the r of the mean of all trials, within rounding, lies in its CI
        assert row.pc_ci_low - 1e-12 <= row.pearson_r <= row.pc_ci_high + 1e-12
        assert row.paper_in_ci == ("inside" if row.pc_ci_low <= row.paper_pc <= row.pc_ci_high else "outside")
    assert table.loc["ppo-cnn", "substitute_for"] == "cnn_authors" and table.loc["ppo-vit", "substitute_for"] == "vit_authors"
    assert pd.isna(table.loc["a2c-cnn_authors", "substitute_for"])
    assert table.loc["ppo-cnn", "network"] == "CNN (avlib's CNN in place of the authors')"
    assert table.loc["a2c-cnn_authors", "network"] == "CNN (authors')"


def test_every_table_names_the_substitutes(authors_runs: Path) -> None:
    tables = authors_runs / "out" / "tables"
    for name in ("final_iqm", "trend", "convergence", "driving", "improvement"):
        md = (tables / f"{name}.md").read_text()
        assert "ppo-cnn (substitute for cnn_authors)" in md and "a2c-vit (substitute for vit_authors)" in md, name
        assert "a2c-cnn_authors (substitute" not in md, name
        assert "cnn_authors" in set(pd.read_csv(tables / f"{name}.csv").filter(like="substitute_for").stack()), name
    assert "CNN (avlib's CNN in place of the authors')" in (tables / "table1.md").read_text()
    assert "CNN (avlib's CNN in place of the authors')" in (tables / "table1.tex").read_text()


def test_the_claims_are_judged_on_the_vista_suites_configurations(authors_runs: Path) -> None:
    table = pd.read_csv(authors_runs / "out" / "tables" / "claims.csv")
    vista = table[table["suite"] == "vista"]
    assert vista[["x", "y"]].values.tolist() == [["ppo-cnn", "reinforce-cnn_authors"],
                                                 ["a2c-cnn_authors", "reinforce-cnn_authors"], ["ppo-vit", "a2c-vit"],
                                                 ["a2c-cnn_authors", "a2c-vit"], ["ppo-cnn", "ppo-vit"]]
    assert "not run" not in set(vista["verdict"])
    assert vista["part"].iloc[0] == "PPO-CNN (avlib's CNN in place of the authors') above REINFORCE-CNN (authors')"
    text = (authors_runs / "paper" / "README.md").read_text()
    assert "  - PPO-CNN (avlib's CNN in place of the authors') above REINFORCE-CNN (authors') (VISTA): **" in text
    assert ". PPO-CNN (avlib's CNN in place of the authors'): final IQM" in text
    assert "Note: every run of both sides is complete, in different numbers of rows (249 and 250)" in text


def test_the_paper_readme_says_what_table1_is_and_shows_the_ci(authors_runs: Path) -> None:
    text = (authors_runs / "paper" / "README.md").read_text()
    assert "Table 1 of the paper is the rows of suite VISTA (`vista`)" in text and "has no runs yet" not in text
    assert "Suite VISTA (avlib's reading of the text) (`vista_text`) holds the same experiment under avlib's previous" \
           " reading" in text and "None of its runs were analysed here." in text
    table = pd.read_csv(authors_runs / "out" / "tables" / "table1.csv").set_index("config")
    row = table.loc["a2c-cnn_authors"]
    assert (f"VISTA A2C-CNN (authors'): PC {row.pearson_r:.3f} (95% CI {row.pc_ci_low:.3f} to {row.pc_ci_high:.3f}, p "
            in text) and f"paper: PC 0.298, p 1.599e-06, {row.paper_in_ci} the CI" in text
    shows = next(line for line in text.splitlines() if line.startswith("| Figure 2 |"))
    assert "ppo-cnn (substitute for cnn_authors), a2c-cnn_authors, reinforce-cnn_authors" in shows
    assert (authors_runs / "paper" / "figures" / "figure2.png").is_file()


def test_the_papers_vista_figures_use_the_authors_window_and_label_substitutes(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    rows = [{"suite": suite, "config": config, "episode": e, "mean": m, "std": 0.0, "min": m, "max": m, "n_seeds": 4,
             "rolling": trend.rolling_mean(curve, 20)[e]}
            for suite, configs in (("vista", ("ppo-cnn", "a2c-cnn_authors", "reinforce-cnn_authors")),
                                   ("racecar", ("a2c-resnet50",)))
            for config in configs for curve in [rng.normal(50, 20, 60)] for e, m in enumerate(curve)]
    curve = pd.DataFrame(rows)
    results = {f.spec.name: f for f in figures.draw_paper_figures(
        curve, tmp_path, window=20, paper_window=10, bars={"vista": 100.0, "racecar": 39.4},
        substitutes={"vista": {"ppo-cnn": "cnn_authors"}}, row_logs={"vista": "authors", "racecar": "evaluation"})}
    fig2 = results["figure2"]
    assert fig2.axis_labels == ("Row of the authors' log (A2C: one update)", "Return the authors logged")
    assert results["figure3"].axis_labels == ("Episode", "Cumulative evaluation reward")
    assert fig2.plotted == ["ppo-cnn", "a2c-cnn_authors", "reinforce-cnn_authors"] and not fig2.missing
    assert fig2.labels[0] == "PPO-CNN (avlib's CNN in place of the authors')" and fig2.labels[1] == "A2C-CNN (authors')"
    assert "rolling mean (10 rows, the authors' window)" in fig2.caption
    assert "substitutes: ppo-cnn: avlib's CNN in place of the authors'" in fig2.caption
    assert results["figure1_left"].missing == ["ppo-vit", "a2c-vit"]
    assert "rolling mean (20 episodes)" in results["figure3"].caption and "substitutes" not in results["figure3"].caption
    drawn = figures.with_rolling(curve, 10)
    one = drawn[(drawn.suite == "vista") & (drawn.config == "ppo-cnn")]
    assert np.allclose(one["rolling"], [one["mean"].iloc[max(0, e - 9):e + 1].mean() for e in range(60)])


def test_a_substitute_spec_draws_its_label_in_the_legend(tmp_path: Path) -> None:
    curve = pd.DataFrame({"suite": "vista", "config": "ppo-vit", "episode": range(5), "mean": 1.0, "std": 0.0,
                          "min": 1.0, "max": 1.0, "n_seeds": 1, "rolling": 1.0})
    spec = plots.FigureSpec("one", "vista", ("ppo-vit",), "t", "beyond the paper")
    result = plots.plot_learning_curves(curve, spec, tmp_path, window=3, bar=100.0, substitutes={"ppo-vit": "vit_authors"})
    assert result.labels == ["PPO-AC-ViT (avlib's AC-ViT in place of the authors')"]


# --- the vista suite without runs: the committed vista_text runs alone --------------------------------------------------

def test_without_vista_runs_the_readme_says_so_and_vista_text_shows_the_papers_values(tmp_path: Path) -> None:
    committed = paths.ROOT / "data" / "runs" / "vista_text"
    if not any(committed.glob("*/*/episodes.csv")):
        pytest.skip("the committed vista_text runs are not in this checkout")
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "vista_text").symlink_to(committed)
    analyze(tmp_path / "runs", tmp_path / "out", FAST, lrs=LRS, figures=False)
    text = build_paper(tmp_path / "out", tmp_path / "paper", transfer_dir=None).read_text()
    assert ("The suite VISTA (`vista`), Table 1 under the authors' protocol, has no runs yet: Table 1 is not reproduced "
            "here yet") in text
    assert "its rows below show the paper's numbers for comparison only" in text
    assert "(no runs of vista/ppo-cnn, vista/reinforce-cnn)" in text
    table = pd.read_csv(tmp_path / "out" / "tables" / "table1.csv").set_index("config")
    assert set(table["suite"]) == {"vista_text"} and table.loc["a2c-cnn", "paper_pc"] == 0.298
    assert table["paper_in_ci"].isin(["inside", "outside"]).all() and table["episodes"].eq(250).all()
    assert next(line for line in text.splitlines() if line.startswith("| Figure 2 |")).count("| — |") >= 1
