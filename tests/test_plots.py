"""The paper's figures, drawn from synthetic runs: files, missing configurations, spreads, determinism."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest
from synthetic_runs import write_synthetic_runs

from avlib import plots
from avlib.analysis import summary
from avlib.analysis.figures import draw_paper_figures
from avlib.analysis.load import load_runs

CONFIGS = {("vista", "ppo-cnn"): (5e-5, 100.0, 150.0), ("vista", "a2c-cnn"): (5e-5, 40.0, 160.0),
           ("vista", "ppo-vit"): (5e-6, 30.0, 110.0), ("racecar", "a2c-resnet50"): (5e-5, 10.0, 25.0)}
BARS = {"vista": 100.0, "racecar": 39.4}


@pytest.fixture(scope="module")
def curve(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("runs")
    write_synthetic_runs(root, episodes=30, seeds=(0, 1), configs=CONFIGS, seed=2)
    return summary.curves(load_runs(root).episodes, window=5)


def test_paper_figures_are_written_as_png_and_pdf(curve, tmp_path: Path) -> None:
    results = draw_paper_figures(curve, tmp_path, window=5, bars=BARS)
    assert [r.spec.name for r in results] == ["figure2", "figure1_left", "figure3"]
    for r in results:
        png, pdf = tmp_path / f"{r.spec.name}.png", tmp_path / f"{r.spec.name}.pdf"
        assert r.files == [png, pdf]
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 5_000
    fig2, fig1, fig3 = results
    assert fig2.plotted == ["ppo-cnn", "a2c-cnn"] and fig2.missing == ["reinforce-cnn"]  # skipped with a note
    assert fig1.plotted == ["ppo-vit"] and fig1.missing == ["a2c-vit"]
    assert fig3.plotted == ["a2c-resnet50"] and fig3.missing == []
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def test_a_figure_with_no_runs_is_still_written(curve, tmp_path: Path) -> None:
    spec = plots.FigureSpec("empty", "vista", ("reinforce-vit",), "nothing", "Figure X")
    result = plots.plot_learning_curves(curve, spec, tmp_path, window=5, bar=100)
    assert result.plotted == [] and result.missing == ["reinforce-vit"] and (tmp_path / "empty.png").exists()


def test_figures_are_byte_identical_when_redrawn(curve, tmp_path: Path) -> None:
    spec = plots.FIGURES[0]
    plots.plot_learning_curves(curve, spec, tmp_path / "a", window=5, bar=100, spread="std")
    plots.plot_learning_curves(curve, spec, tmp_path / "b", window=5, bar=100, spread="std")
    for ext in ("png", "pdf"):
        assert (tmp_path / "a" / f"figure2.{ext}").read_bytes() == (tmp_path / "b" / f"figure2.{ext}").read_bytes()
    minmax = plots.plot_learning_curves(curve, spec, tmp_path / "c", window=5, bar=100, spread="minmax")
    assert minmax.files[0].read_bytes() != (tmp_path / "a" / "figure2.png").read_bytes()


def test_unknown_spread_is_rejected(curve, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="spread: 'iqr' is not allowed"):
        plots.plot_learning_curves(curve, plots.FIGURES[0], tmp_path, window=5, bar=100, spread="iqr")


def test_each_figure_draws_its_suites_bar_and_baselines(curve, tmp_path: Path) -> None:
    baselines = pd.DataFrame({"suite": ["vista", "vista", "racecar", "racecar"],
                              "baseline": ["zero", "scripted", "zero", "scripted"],
                              "return_mean": [12.0, 143.6, 1.5, 56.6]})
    fig2, fig1, fig3 = draw_paper_figures(curve, tmp_path / "with", window=5, bars=BARS, baselines=baselines)
    assert fig2.references == ["zero baseline (12.0)", "scripted baseline (143.6)", "convergence bar (100)"]
    assert fig3.references == ["zero baseline (1.5)", "scripted baseline (56.6)", "convergence bar (39.4)"]
    plain = draw_paper_figures(curve, tmp_path / "without", window=5, bars=BARS)
    assert [r.references for r in plain] == [["convergence bar (100)"]] * 2 + [["convergence bar (39.4)"]]
    assert (tmp_path / "with" / "figure3.png").read_bytes() != (tmp_path / "without" / "figure3.png").read_bytes()
    with pytest.raises(KeyError, match="none for suite 'racecar'"):
        draw_paper_figures(curve, tmp_path, window=5, bars={"vista": 100.0})


def test_baseline_lines_have_distinct_styles() -> None:
    styles = [plots.BASELINE_STYLES[name] for name in ("zero", "scripted")]
    assert styles[0] != styles[1] and styles[0]["linestyle"] == ":" and styles[1]["linestyle"] == "-."
