"""Analysis: statistics on constructed curves with known answers, run loading, and the analysis stage."""

from __future__ import annotations

import argparse
import json
import math
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps
from synthetic_runs import write_run, write_synthetic_runs

from avlib import config as avlib_config
from avlib.analysis import stats, trend
from avlib.analysis.config import AnalysisConfig, from_params
from avlib.analysis.load import RunsError, load_runs, read_run
from avlib.analysis.paper import build_paper, write_video
from avlib.analysis.pipeline import analyze

SMALL = {("vista", "ppo-cnn"): (5e-5, 100.0, 150.0), ("vista", "a2c-cnn"): (5e-5, 40.0, 160.0),
         ("vista", "reinforce-cnn"): (5e-5, 20.0, 40.0), ("racecar", "a2c-resnet50"): (5e-5, 10.0, 25.0)}
FAST = replace(from_params(avlib_config.load(), bootstrap_reps=300)[0], substitutes={})
"""The shipped suites' bars and titles, few resamples; the synthetic runs stand for the paper's rows themselves (no
substitutes: their labels are tested on their own)."""


@pytest.fixture(scope="module")
def runs_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    write_synthetic_runs(root, episodes=40, seeds=(0, 1, 2), configs=SMALL, seed=1)
    return root


@pytest.fixture(scope="module")
def analysis(runs_root: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("analysis")
    return analyze(runs_root, out, FAST, figures=False), out


# --- statistics ------------------------------------------------------------------------------------------------

def test_pearson_of_a_perfect_line_is_one_and_matches_scipy() -> None:
    r, p = stats.pearson_trend(3.0 * np.arange(50) + 2.0)
    assert r == pytest.approx(1.0) and p < 1e-30
    r, _ = stats.pearson_trend(-np.arange(10.0), np.arange(1, 11))
    assert r == pytest.approx(-1.0)
    y = np.random.default_rng(0).normal(size=40)
    ref = sps.pearsonr(np.arange(40), y)
    assert stats.pearson_trend(y) == (pytest.approx(ref.statistic), pytest.approx(ref.pvalue))


def test_pearson_and_spearman_are_nan_for_a_flat_or_tiny_curve() -> None:
    assert all(math.isnan(v) for v in stats.pearson_trend(np.zeros(20)))
    assert all(math.isnan(v) for v in stats.spearman_trend(np.array([1.0, 2.0])))
    assert stats.pearson_trend(np.array([3.0, 1.0])) == (pytest.approx(-1.0), pytest.approx(1.0))  # as scipy
    rho, _ = stats.spearman_trend(np.exp(np.arange(10.0)))  # monotone, not linear
    assert rho == pytest.approx(1.0)


def test_iqm_hand_computed() -> None:
    assert stats.iqm([4, 1, 3, 2]) == 2.5  # drops 1 and 4
    assert stats.iqm(np.arange(1, 9)) == 4.5  # mean of 3, 4, 5, 6
    assert stats.iqm([10, 1, 100, 2, 3]) == 5.0  # floor(5/4) = 1 cut each end: mean of 2, 3, 10
    assert stats.iqm([7.0]) == 7.0
    x = np.random.default_rng(3).normal(size=37)
    assert stats.iqm(x) == pytest.approx(sps.trim_mean(x, 0.25))
    np.testing.assert_allclose(stats.iqm(np.array([[1, 2, 3, 4], [5, 6, 7, 800]]), axis=1), [2.5, 6.5])


def test_bootstrap_ci_is_deterministic_for_a_seed_and_contains_the_true_value() -> None:
    scores = 10.0 + np.linspace(-2.0, 2.0, 41) ** 3  # symmetric about 10: the IQM is exactly 10
    a = stats.stratified_bootstrap_ci(scores, reps=2000, seed=5)
    b = stats.stratified_bootstrap_ci(scores, reps=2000, seed=5)
    c = stats.stratified_bootstrap_ci(scores, reps=2000, seed=6)
    assert a == b and a != c
    assert a.value == pytest.approx(10.0) and a.low < 10.0 < a.high
    wide = stats.stratified_bootstrap_ci(scores, reps=2000, seed=5, confidence=0.99)
    assert wide.low <= a.low and wide.high >= a.high


def test_bootstrap_ci_covers_the_true_iqm_about_95_percent_of_the_time() -> None:
    rng = np.random.default_rng(11)
    covered = 0
    for i in range(100):
        ci = stats.stratified_bootstrap_ci(rng.normal(10.0, 1.0, 40), reps=1000, seed=i)
        covered += ci.low < 10.0 < ci.high
    assert 85 <= covered <= 100, covered


def test_bootstrap_is_stratified_by_task() -> None:
    # Resampling within each task keeps 3 scores of task A and 5 of task B in every resample, so the pooled
    # mean never moves; an unstratified bootstrap over all 8 scores would spread it.
    ci = stats.stratified_bootstrap_ci([np.zeros(3), np.ones(5)], statistic=lambda a: a.mean(axis=1), reps=500)
    assert (ci.value, ci.low, ci.high) == (0.625, 0.625, 0.625)
    two_d = stats.stratified_bootstrap_ci(np.array([[0.0, 1.0], [0.0, 1.0]]), statistic=lambda a: a.mean(axis=1))
    assert (two_d.low, two_d.high) == (0.5, 0.5)
    with pytest.raises(ValueError, match="at least one run"):
        stats.stratified_bootstrap_ci([np.zeros(3), np.array([])])


def test_probability_of_improvement() -> None:
    dominated = stats.probability_of_improvement(np.array([5.0, 6, 7]), np.array([1.0, 2, 3]), reps=500)
    assert (dominated.value, dominated.low, dominated.high) == (1.0, 1.0, 1.0)
    assert stats.probability_of_improvement(np.array([1.0, 2]), np.array([5.0, 6]), reps=200).value == 0.0
    assert stats.probability_of_improvement(np.array([1.0, 3]), np.array([2.0]), reps=200).value == 0.5
    assert stats.probability_of_improvement(np.array([2.0, 2]), np.array([2.0, 2]), reps=200).value == 0.5  # ties: half
    x, y = np.random.default_rng(1).normal(1, 1, 20), np.random.default_rng(2).normal(0, 1, 20)
    mw = sps.mannwhitneyu(x, y).statistic / (20 * 20)
    ci = stats.probability_of_improvement(x, y, reps=1000)
    assert ci.value == pytest.approx(mw) and ci.low < ci.value < ci.high
    with pytest.raises(ValueError, match="same tasks"):
        stats.probability_of_improvement([x, x], [y])


# --- trend tests -----------------------------------------------------------------------------------------------

def test_mann_kendall_hand_computed() -> None:
    up = trend.mann_kendall(np.array([1.0, 2.0, 3.0, 4.0]))
    assert up.s == 6 and up.tau == 1.0 and up.sen_slope == 1.0
    mixed = trend.mann_kendall(np.array([3.0, 1.0, 2.0]))
    assert mixed.s == -1  # (3,1) down, (3,2) down, (1,2) up
    assert trend.sen_slope(2.5 * np.arange(30.0) + 1) == pytest.approx(2.5)


def _ar1(n: int, phi: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.zeros(n)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + rng.normal()
    return x


def test_trend_tests_separate_white_noise_from_a_trend() -> None:
    noise = np.random.default_rng(0).normal(size=250)
    line = 0.02 * np.arange(250) + np.random.default_rng(1).normal(size=250)
    assert trend.mann_kendall(noise).p > 0.05 and trend.pearson_effective_n(noise)[1] > 0.05
    assert trend.mann_kendall(line).p < 1e-6 and trend.pearson_effective_n(line)[1] < 1e-6


def test_autocorrelation_widens_the_trend_p_value() -> None:
    # AR(1) noise without trend fools the independent-episode tests; the corrections must be more cautious.
    walk = _ar1(250, 0.9, seed=0)
    mk = trend.mann_kendall(walk)
    r, p_eff, n_eff = trend.pearson_effective_n(walk)
    assert mk.correction > 2 and mk.p > mk.p_naive and mk.p_naive < 1e-3
    assert n_eff < 50 and p_eff > stats.pearson_trend(walk)[1]
    assert r == pytest.approx(stats.pearson_trend(walk)[0])
    white = trend.mann_kendall(np.random.default_rng(0).normal(size=250))
    assert white.correction >= 1.0  # floored: chance negative lags never shrink the variance


def test_rolling_mean_and_convergence() -> None:
    np.testing.assert_allclose(trend.rolling_mean(np.array([1.0, 2, 3, 4]), 2), [1, 1.5, 2.5, 3.5])
    episodes = np.arange(1, 8)
    y = np.array([0, 0, 200, 200, 50, 200, 200.0])
    assert trend.convergence_episode(y, episodes, bar=100, window=1) == 6  # the dip at episode 5 resets it
    assert trend.convergence_episode(y, episodes, bar=100, window=3) == 4  # rolling: 0,0,67,133,150,150,150
    assert trend.convergence_episode(y[:5], episodes[:5], bar=100, window=1) is None
    assert trend.convergence_episode(np.full(5, 150.0), episodes[:5], bar=100, window=20) == 1


# --- loading ---------------------------------------------------------------------------------------------------

def test_load_runs_builds_one_tidy_table(runs_root: Path) -> None:
    runs = load_runs(runs_root)
    df = runs.episodes
    assert list(df.columns[:7]) == ["suite", "config", "algo", "model", "seed", "env_id", "lr"]
    assert len(df) == 4 * 3 * 40 and runs.notes == []
    assert set(df["config"]) == {c for _, c in SMALL} and set(df["seed"]) == {0, 1, 2}
    assert df.loc[df.config == "a2c-resnet50", "suite"].unique().tolist() == ["racecar"]
    assert "time_limit" in set(df["eval_terminal"])  # empty terminal cells mean truncation


def _one_run(root: Path, name: str = "seed0", n: int = 5, **meta) -> Path:
    rng = np.random.default_rng(0)
    kwargs = {"algo": "ppo", "model": "cnn", "seed": 0, "lr": 5e-5, "env_id": "avlib/VistaLane-v0"} | meta
    return write_run(root / "vista" / "ppo-cnn" / name, np.linspace(0, 100, n), rng, **kwargs)


def test_missing_column_names_the_file_and_the_column(tmp_path: Path) -> None:
    run = _one_run(tmp_path)
    csv = run / "episodes.csv"
    pd.read_csv(csv).drop(columns=["eval_completion"]).to_csv(csv, index=False)
    with pytest.raises(RunsError, match=r"episodes\.csv: missing column\(s\) eval_completion"):
        load_runs(tmp_path)
    with pytest.raises(ValueError, match=str(csv)):
        read_run(run)


def _put_text(csv: Path, column: str, index: int, text: str) -> pd.DataFrame:
    """Write ``text`` into one cell of a numeric column of ``csv``; returns the table as it was read."""
    df = pd.read_csv(csv)
    bad = df.copy()
    bad[column] = bad[column].astype(object)
    bad.loc[index, column] = text
    bad.to_csv(csv, index=False)
    return df


def test_bad_cells_and_repeated_episodes_are_named(tmp_path: Path) -> None:
    run = _one_run(tmp_path)
    csv = run / "episodes.csv"
    _put_text(csv, "eval_return", 2, "oops")
    with pytest.raises(RunsError, match=r"column eval_return row 3: 'oops' is not a finite number"):
        read_run(run)
    df = pd.read_csv(csv)
    df["eval_return"] = 1.0
    df.loc[3, "episode"] = df.loc[2, "episode"]
    df.to_csv(csv, index=False)
    with pytest.raises(RunsError, match="appears twice"):
        read_run(run)


def test_trial_slots_skipped_markers_and_metadata(tmp_path: Path) -> None:
    _one_run(tmp_path, "trial0", seed=7, lr=None)
    skipped = tmp_path / "vista" / "ppo-cnn" / "trial1"
    skipped.mkdir()
    (skipped / "skipped.json").write_text("{}")
    runs = load_runs(tmp_path, lrs={("vista", "ppo-cnn"): 3e-4})
    assert runs.episodes["seed"].unique().tolist() == [7]  # run.json's seed, not the slot number
    assert runs.episodes["lr"].unique().tolist() == [3e-4]  # from params where run.json has none
    with pytest.raises(FileNotFoundError, match="no runs found"):
        load_runs(tmp_path / "vista")
    _one_run(tmp_path, "seed3", seed=4)
    with pytest.raises(RunsError, match="contradicts the folder name"):
        load_runs(tmp_path)


def test_incomplete_runs_are_noted(tmp_path: Path) -> None:
    run = _one_run(tmp_path, n=6)
    meta = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(meta | {"episodes": 10}))
    assert "6 of 10 planned episodes" in load_runs(tmp_path).notes[0]


@pytest.mark.parametrize(("key", "value", "message"), [("episodes", 4.5, "episodes=4.5 is not a whole number"),
                                                       ("lr", {}, "lr='{}' is not a number"),
                                                       ("episodes", "x" * 200, "episodes='x{80}' is not a whole number")])
def test_bad_run_json_values_are_named_not_truncated(tmp_path: Path, key: str, value: object, message: str) -> None:
    run = _one_run(tmp_path, n=6)
    meta = json.loads((run / "run.json").read_text())
    (run / "run.json").write_text(json.dumps(meta | {key: value}))
    with pytest.raises(RunsError, match=rf"run.json: {message}"):
        load_runs(tmp_path)


# --- the analysis stage ----------------------------------------------------------------------------------------

def test_table1_is_pearson_of_the_trial_mean(analysis) -> None:
    result, out = analysis
    table = pd.read_csv(out / "tables" / "table1.csv")
    assert table["config"].tolist() == ["reinforce-cnn", "a2c-cnn", "ppo-cnn", "a2c-resnet50"]  # paper order
    runs = result.runs
    for row in table.itertuples():
        mean = runs[runs.config == row.config].groupby("episode")["eval_return"].mean()
        ref = sps.pearsonr(mean.index.to_numpy(), mean.to_numpy())
        assert row.pearson_r == pytest.approx(ref.statistic, abs=1e-12) and row.p_value == pytest.approx(ref.pvalue)
        assert row.trials == 3 and row.episodes == 40 and row.lr == 5e-5
    md = (out / "tables" / "table1.md").read_text()
    assert md.startswith("| Suite | Algorithm | NN | LR | PC | PC CI low | PC CI high | p-value |")
    assert "| VISTA | PPO | CNN | 5e-5 |" in md
    tex = (out / "tables" / "table1.tex").read_text()
    assert r"\begin{tabular}" in tex and r"\toprule" in tex and "REINFORCE & CNN & 5e-5" in tex


def test_final_iqm_improvement_and_driving_tables(analysis) -> None:
    result, _ = analysis
    final = result.final
    assert (final["k"] == 20).all() and len(final) == 12
    iqm = result.iqm.set_index("config")
    for config, f in final.groupby("config"):
        assert iqm.loc[config, "iqm"] == pytest.approx(stats.iqm(f["final"].to_numpy()))
        assert iqm.loc[config, "ci_low"] <= iqm.loc[config, "iqm"] <= iqm.loc[config, "ci_high"]
    poi = result.tables["improvement"]
    assert set(poi["suite"]) == {"vista"} and len(poi) == 3  # racecar has a single configuration
    pair = poi[(poi.x == "reinforce-cnn") & (poi.y == "a2c-cnn")].iloc[0]
    assert pair.p_improvement == 0.0  # synthetic REINFORCE ends far below A2C
    driving = result.tables["driving"]
    shares = driving.filter(like="share_").sum(axis=1)
    np.testing.assert_allclose(shares, 1.0)
    runs = result.runs
    r = runs[runs.config == "ppo-cnn"]
    expected = r["eval_terminal"].eq("crash").sum() / (r["eval_distance_m"].sum() / 1000)
    assert driving.set_index("config").loc["ppo-cnn", "collisions_per_km"] == pytest.approx(expected)


def test_short_runs_shrink_the_final_window(tmp_path: Path) -> None:
    write_synthetic_runs(tmp_path / "runs", episodes=6, seeds=(0, 1), configs={("vista", "ppo-cnn"): (5e-5, 0, 10)})
    result = analyze(tmp_path / "runs", tmp_path / "out", FAST, figures=False)
    assert result.final["k"].unique().tolist() == [6]
    conv = result.tables["convergence"].iloc[0]
    assert pd.isna(conv["episode"]) and "never" in (tmp_path / "out" / "tables" / "convergence.md").read_text()


def test_metrics_json_and_plots_csv(analysis) -> None:
    _, out = analysis
    metrics = json.loads((out / "metrics.json").read_text(), parse_constant=lambda c: pytest.fail(f"{c} in JSON"))
    assert set(metrics) == {"vista/reinforce-cnn", "vista/a2c-cnn", "vista/ppo-cnn", "racecar/a2c-resnet50"}
    entry = metrics["vista/ppo-cnn"]
    assert {"pearson_r", "pearson_p", "iqm_final", "iqm_ci_low", "iqm_ci_high", "mk_p_hamed_rao", "convergence_episode",
            "completion_mean", "collisions_per_km"} <= set(entry)
    assert all(not isinstance(v, dict | list) for v in entry.values())
    curves = pd.read_csv(out / "curves.csv")
    assert list(curves.columns[:4]) == ["suite", "config", "episode", "eval_return_mean"]
    assert len(curves) == 4 * 40 and (curves["n_seeds"] == 3).all()
    wide = pd.read_csv(out / "tables" / "curves_vista.csv")
    assert list(wide.columns) == ["episode", "reinforce-cnn", "a2c-cnn", "ppo-cnn"]


def test_analysis_outputs_are_deterministic(runs_root: Path, analysis, tmp_path: Path) -> None:
    _, first = analysis
    analyze(runs_root, tmp_path, FAST, figures=False)
    for name in ("tables/table1.csv", "tables/final_iqm.csv", "tables/improvement.csv", "tables/trend.csv",
                 "metrics.json", "curves.csv"):
        assert (tmp_path / name).read_bytes() == (first / name).read_bytes(), name


def test_settings_from_params_and_flags() -> None:
    params = avlib_config.load()
    params.analysis.rolling_window = 7
    cfg, lrs = from_params(params, last_k=5, convergence_bar={"racecar": 30.0})
    assert (cfg.rolling_window, cfg.last_k) == (7, 5)
    assert cfg.convergence_bar == {"vista": 100.0, "vista_text": 100.0, "racecar": 30.0, "vista_well_posed": 177.2,
                                   "vista_off_policy": 177.2, "vista_overtake": 115.3, "vista_overtake_off_policy": 115.3,
                                   "racecar_off_policy": 39.4}
    assert lrs[("vista", "ppo-vit")] == 5e-6 and lrs[("racecar", "a2c-resnet50")] == 5e-5
    assert cfg.substitutes == {"vista": {"ppo-cnn": "cnn_authors", "a2c-vit": "vit_authors",
                                         "ppo-vit": "vit_authors"}}
    assert cfg.paper_rolling_window == 10
    with pytest.raises(ValueError, match="last_k"):
        from_params(None, last_k=0)


def test_analyze_command(runs_root: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from avlib.commands import analyze as command

    parser = argparse.ArgumentParser()
    command.register(parser)
    args = parser.parse_args([str(runs_root), "--out", str(tmp_path), "--reps", "200", "--no-figures"])
    assert args.func(args) == 0
    out = capsys.readouterr().out  # the shipped params.yaml: vista's ppo-cnn stands in for the authors' CNN
    assert "vista/ppo-cnn (substitute for cnn_authors): PC" in out and "vista/a2c-cnn: PC" in out and " (CI " in out
    assert (tmp_path / "tables" / "table1.tex").exists()
    args = parser.parse_args([str(tmp_path / "nothing"), "--out", str(tmp_path)])
    with pytest.raises(FileNotFoundError, match="runs folder does not exist"):
        args.func(args)


# --- paper outputs ---------------------------------------------------------------------------------------------

def test_paper_readme_is_generated_from_the_outputs(analysis, tmp_path: Path) -> None:
    result, out = analysis
    paper = tmp_path / "paper"
    write_video([np.zeros((16, 16, 3), np.uint8)] * 2, paper / "videos" / "ppo-cnn.gif")
    text = build_paper(out, paper).read_text()
    assert "Table 1" in text and "figures/figure2.png" in text and "videos/ppo-cnn.gif" in text
    assert "Figure 1 (left)" in text and "ppo-vit, a2c-vit" in text  # not run: listed, not drawn
    row = result.table1.set_index("config").loc["a2c-cnn"]
    assert f"PC {row.pearson_r:.3f}" in text
    iqm = result.iqm.set_index("config").loc["a2c-cnn"]
    assert f"final IQM {iqm.iqm:.1f} (95% CI {iqm.ci_low:.1f} to {iqm.ci_high:.1f}" in text
    assert (paper / "tables" / "table1.tex").exists() and (paper / "figures" / "figure3.pdf").exists()


def test_write_video_gif_and_mp4(tmp_path: Path) -> None:
    import imageio.v3 as iio

    frames = [np.full((24, 32, 3), 20 * i, np.uint8) for i in range(6)]
    gif = write_video(frames, tmp_path / "v.gif", fps=10)
    back = iio.imread(gif)
    assert back.shape == (6, 24, 32, 3) and back[3].mean() == pytest.approx(60, abs=2)
    mp4 = write_video([f / 255.0 for f in frames], tmp_path / "v.mp4")
    assert mp4.stat().st_size > 0 and not list(tmp_path.glob(".*tmp*"))
    with pytest.raises(ValueError, match="frame 1 has shape"):
        write_video([frames[0], np.zeros((5, 5, 3), np.uint8)], tmp_path / "bad.gif")
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "empty.gif")
    with pytest.raises(ValueError, match="suffix"):
        write_video(frames, tmp_path / "v.avi")


def test_reads_the_trainers_own_csv_format(tmp_path: Path) -> None:
    records = pytest.importorskip("avlib.train.records")
    rows = [{"episode": i, "train_return": 10.0 * i, "train_steps": 50, "eval_return": 12.0 * i, "eval_steps": 60,
             "eval_completion": 0.1 * i, "eval_terminal": "out_of_lane" if i % 2 else None, "env_steps": 50 * i,
             "wall_s": 1.5 * i, "policy_loss": 0.1, "value_loss": None, "entropy": 0.9, "grad_norm": 1.0}
            for i in range(1, 6)]  # 1-based episodes; REINFORCE leaves value_loss empty
    run = tmp_path / "vista" / "reinforce-cnn" / "trial0"
    run.mkdir(parents=True)
    from avlib.algos import algorithm_class

    records.write_csv(run / "episodes.csv", rows, records.columns(algorithm_class("reinforce").diagnostics))
    (run / "run.json").write_text(json.dumps({"algo": "reinforce", "model": "cnn", "seed": 3, "lr": 5e-5,
                                              "env_id": "avlib/VistaLaneObstacle-v0", "episodes": 5}))
    df = load_runs(tmp_path).episodes
    assert df["episode"].tolist() == [1, 2, 3, 4, 5] and df["value_loss"].isna().all()
    # An off-policy run's CSV has its own diagnostics (no policy or value loss) and loads beside it.
    sac = tmp_path / "vista" / "sac-cnn" / "trial0"
    sac.mkdir(parents=True)
    records.write_csv(sac / "episodes.csv", [{**r, "critic_loss": 0.5, "alpha": 0.2} for r in rows],
                      records.columns(algorithm_class("sac").diagnostics))
    (sac / "run.json").write_text(json.dumps({"algo": "sac", "model": "cnn", "seed": 3, "lr": 3e-4,
                                              "env_id": "avlib/VistaLaneObstacle-v0", "episodes": 5}))
    both = load_runs(tmp_path).episodes
    assert both.groupby("config")["critic_loss"].count().to_dict() == {"reinforce-cnn": 0, "sac-cnn": 5}
    shutil.rmtree(sac)
    assert df["eval_terminal"].tolist() == ["out_of_lane", "time_limit"] * 2 + ["out_of_lane"]
    result = analyze(tmp_path, tmp_path / "out", FAST, figures=False)
    assert result.table1["pearson_r"].iloc[0] == pytest.approx(1.0)


def test_terminal_causes_of_several_eval_episodes_are_counted_each() -> None:
    from avlib.analysis.summary import terminal_causes

    causes = terminal_causes(pd.Series(["crash|out_of_lane", "time_limit", "crash|"]))
    assert causes.tolist() == ["crash", "out_of_lane", "time_limit", "crash", "time_limit"]


# --- incomplete runs -------------------------------------------------------------------------------------------

PLANNED = 40
CUT = 25


@pytest.fixture
def cut_runs(tmp_path: Path) -> Path:
    """4 runs of 40 planned episodes; seed 3 stopped after 25 with a high tail, so the naive mean jumps at 25."""
    root = tmp_path / "runs"
    rng = np.random.default_rng(4)
    for seed in range(4):
        curve = 50.0 + rng.normal(0, 5, PLANNED)
        n = CUT if seed == 3 else PLANNED
        run = write_run(root / "vista" / "ppo-cnn" / f"seed{seed}", curve[:n] + (150.0 if seed == 3 else 0.0), rng,
                        algo="ppo", model="cnn", seed=seed, lr=5e-5, env_id="avlib/VistaLaneObstacle-v0")
        meta = json.loads((run / "run.json").read_text())
        status = "diverged" if seed == 3 else "complete"
        (run / "run.json").write_text(json.dumps(meta | {"episodes": PLANNED, "status": status}))
    return root


def _pearson_of_mean(runs: pd.DataFrame, seeds: list[int], episodes: int) -> float:
    r = runs[runs.seed.isin(seeds) & (runs.episode < episodes)]
    mean = r.groupby("episode")["eval_return"].mean()
    assert len(mean) == episodes
    return sps.pearsonr(mean.index.to_numpy(), mean.to_numpy()).statistic


def test_an_incomplete_run_puts_all_runs_on_their_common_episodes(cut_runs: Path, tmp_path: Path) -> None:
    loaded = load_runs(cut_runs).episodes
    naive = loaded.groupby("episode")["eval_return"].mean()  # 4 trials to episode 24, then 3: a step down
    naive_r = sps.pearsonr(naive.index.to_numpy(), naive.to_numpy()).statistic
    result = analyze(cut_runs, tmp_path / "out", FAST, figures=False)
    row = result.table1.iloc[0]
    expected = _pearson_of_mean(loaded, [0, 1, 2, 3], CUT)
    assert row.pearson_r == pytest.approx(expected, abs=1e-12) and abs(row.pearson_r - naive_r) > 0.1
    assert (row.trials, row.episodes, row.basis) == (4, CUT, f"common {CUT} of {PLANNED} (1 incomplete)")
    # every other table reads the same analysed episodes
    assert result.curves["episode"].max() == CUT - 1 and (result.curves["n_seeds"] == 4).all()
    assert result.runs.groupby("seed").size().tolist() == [CUT] * 4
    assert result.tables["trend"].iloc[0].pearson_r == pytest.approx(expected, abs=1e-12)
    tail = loaded[loaded.episode.between(CUT - 20, CUT - 1)].groupby("seed")["eval_return"].mean()
    np.testing.assert_allclose(result.final.sort_values("seed")["final"], tail.to_numpy())
    assert result.tables["convergence"].iloc[0].runs == 4
    for name in ("table1.csv", "table1.md", "table1.tex"):
        assert f"common {CUT} of {PLANNED} (1 incomplete)" in (tmp_path / "out" / "tables" / name).read_text(), name
    assert any("seed 3: 25 of 40 episodes, status diverged" in n for n in result.notes)
    text = build_paper(tmp_path / "out", tmp_path / "paper").read_text()
    assert f"4 trials x {CUT} episodes, common {CUT} of {PLANNED} (1 incomplete)" in text


def test_excluding_incomplete_runs_keeps_the_complete_ones(cut_runs: Path, tmp_path: Path) -> None:
    loaded = load_runs(cut_runs).episodes
    result = analyze(cut_runs, tmp_path / "out", replace(FAST, incomplete="exclude"), figures=False)
    row = result.table1.iloc[0]
    assert row.pearson_r == pytest.approx(_pearson_of_mean(loaded, [0, 1, 2], PLANNED), abs=1e-12)
    assert (row.trials, row.episodes, row.basis) == (3, PLANNED, "3 complete, 1 incomplete excluded")
    assert sorted(result.final["seed"]) == [0, 1, 2] and result.iqm.iloc[0].runs == 3


def test_a_run_not_marked_complete_is_incomplete_even_with_every_row(cut_runs: Path, tmp_path: Path) -> None:
    from avlib.analysis.basis import analysed_runs

    run = cut_runs / "vista" / "ppo-cnn" / "seed1"
    (run / "run.json").write_text(json.dumps(json.loads((run / "run.json").read_text()) | {"status": "running"}))
    loaded = load_runs(cut_runs)
    assert loaded.runs.set_index("seed")["complete"].tolist() == [True, False, True, False]
    basis = analysed_runs(loaded.episodes, loaded.runs, "exclude").table.iloc[0]
    assert basis.basis == "2 complete, 2 incomplete excluded"


def test_all_complete_runs_say_so(analysis) -> None:
    result, out = analysis
    assert (result.table1["basis"] == "3 complete").all() and (result.table1["trials"] == 3).all()
    assert "| 3 complete |" in (out / "tables" / "table1.md").read_text()


# --- convergence bar per suite ---------------------------------------------------------------------------------

def test_the_convergence_bar_is_per_suite(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    write_run(tmp_path / "racecar" / "a2c-resnet50" / "seed0", np.full(30, 45.0), rng, algo="a2c", model="resnet50",
              seed=0, lr=5e-5, env_id="avlib/RacecarLane-v0")
    write_run(tmp_path / "vista" / "ppo-cnn" / "seed0", np.full(30, 90.0), rng, algo="ppo", model="cnn", seed=0,
              lr=5e-5, env_id="avlib/VistaLaneObstacle-v0")
    result = analyze(tmp_path, tmp_path / "out", FAST, figures=False)
    conv = result.tables["convergence"].set_index("suite")
    assert conv.loc["racecar", "episode"] == 0 and conv.loc["racecar", "bar"] == pytest.approx(39.4)  # 45 >= 39.4
    assert pd.isna(conv.loc["vista", "episode"]) and conv.loc["vista", "bar"] == 100.0  # 90 < 100
    assert result.metrics["racecar/a2c-resnet50"]["convergence_episode"] == 0
    assert result.metrics["vista/ppo-cnn"]["convergence_episode"] is None
    manifest = json.loads((tmp_path / "out" / "tables" / "manifest.json").read_text())
    shipped = avlib_config.load().suites
    assert manifest["settings"]["convergence_bar"] == {name: s.convergence_bar for name, s in shipped.items()}
    readme = build_paper(tmp_path / "out", tmp_path / "p").read_text()
    assert "convergence bar per suite: VISTA 100, " in readme and ", Racecar 39.4, " in readme


def test_a_suite_without_a_bar_is_an_error_unless_there_is_a_default() -> None:
    from avlib import config, paths
    from avlib.analysis.config import suite_bar

    cfg = AnalysisConfig(convergence_bar={"vista": 100.0})
    with pytest.raises(KeyError, match="none for suite 'racecar'.*add suite 'racecar' with its convergence_bar"):
        cfg.bar("racecar")
    assert suite_bar({"vista": 100.0, "default": 5.0}, "vista_well_posed") == 5.0
    params, _ = from_params(config.load(paths.ROOT / "params.yaml"))
    assert params.bar("vista") == 100.0 and params.bar("racecar") < 56.65  # below the scripted driver's lap
    assert params.incomplete in ("common", "exclude")


def test_a_comparison_pairs_configurations_across_its_suites_and_draws_them_together(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    levels = {("on", "a2c-cnn"): 120.0, ("on", "ppo-cnn"): 200.0, ("off", "sac-cnn"): 60.0}
    for (suite, config), level in levels.items():
        algo, _, model = config.partition("-")
        for seed in range(3):
            write_run(tmp_path / suite / config / f"seed{seed}", np.full(30, level + seed), rng, algo=algo,
                      model=model, seed=seed, lr=5e-5, env_id="avlib/VistaLaneObstacle-v0")
    cfg = AnalysisConfig(bootstrap_reps=300, convergence_bar={"on": 150.0, "off": 150.0, "default": 100.0},
                         comparisons={"both": ["on", "off"]})
    result = analyze(tmp_path, tmp_path / "out", cfg)
    table = result.tables["improvement"]
    pairs = {(r.suite, r.x, r.y): r.p_improvement for r in table.itertuples()}
    assert pairs == {("on", "a2c-cnn", "ppo-cnn"): 0.0, ("both", "a2c-cnn", "sac-cnn"): 1.0,
                     ("both", "ppo-cnn", "sac-cnn"): 1.0}  # no within-suite pair repeated under the comparison
    figure = next(f for f in result.figures if f.spec.name == "compare_both")
    assert figure.plotted == ["a2c-cnn", "ppo-cnn", "sac-cnn"] and figure.references == ["convergence bar (150)"]
    assert (tmp_path / "out" / "figures" / "compare_both.png").stat().st_size > 0
    assert {f.spec.name for f in result.figures} >= {"suite_on", "suite_off"}  # each suite keeps its own figure
    manifest = json.loads((tmp_path / "out" / "tables" / "manifest.json").read_text())
    assert manifest["settings"]["comparisons"] == {"both": ["on", "off"]}
    assert "compare_both" in build_paper(tmp_path / "out", tmp_path / "paper").read_text()


def test_a_comparison_with_runs_in_one_suite_draws_no_extra_figure(tmp_path: Path) -> None:
    write_run(tmp_path / "on" / "ppo-cnn" / "seed0", np.full(30, 90.0), np.random.default_rng(0), algo="ppo",
              model="cnn", seed=0, lr=5e-5, env_id="avlib/VistaLaneObstacle-v0")
    cfg = AnalysisConfig(bootstrap_reps=300, convergence_bar={"default": 50.0}, comparisons={"both": ["on", "off"]})
    result = analyze(tmp_path, tmp_path / "out", cfg)
    assert "compare_both" not in {f.spec.name for f in result.figures}
    assert result.tables["improvement"].empty
    # one configuration in both suites: its name would stand for two sets of runs, so no cross-suite pairs
    for config, level in (("ppo-cnn", 10.0), ("sac-cnn", 50.0)):
        algo, _, model = config.partition("-")
        write_run(tmp_path / "off" / config / "seed0", np.full(30, level), np.random.default_rng(1), algo=algo,
                  model=model, seed=0, lr=5e-5, env_id="avlib/VistaLaneObstacle-v0")
    table = analyze(tmp_path, tmp_path / "out", cfg, figures=False).tables["improvement"]
    assert list(zip(table.suite, table.x, table.y, strict=True)) == [("off", "ppo-cnn", "sac-cnn")]


def test_a_comparison_draws_each_baseline_once_from_its_first_suite() -> None:
    from avlib.analysis.comparisons import pooled_baselines

    table = pd.DataFrame({"suite": ["off", "off", "on", "on", "x"],
                          "baseline": ["zero", "scripted", "zero", "avoider", "zero"],
                          "return_mean": [1.0, 2.0, 3.0, 4.0, 5.0]})
    lines = pooled_baselines(table, {"both": ["on", "off"]})
    assert list(zip(lines.suite, lines.baseline, lines.return_mean, strict=True)) == [
        ("both", "zero", 3.0), ("both", "avoider", 4.0), ("both", "scripted", 2.0)]


# --- baselines -------------------------------------------------------------------------------------------------

BASELINE_LEVELS = {("vista", "zero"): 12.0, ("vista", "scripted"): 140.0, ("racecar", "zero"): 2.0,
                   ("racecar", "scripted"): 56.0}
ENV_IDS = {"vista": "avlib/VistaLaneObstacle-v0", "racecar": "avlib/RacecarLane-v0"}


def _write_baselines(folder: Path, episodes: int = 8) -> Path:
    from avlib.columns import BASELINE_COLUMNS as COLUMNS

    folder.mkdir(parents=True, exist_ok=True)
    for suite in ("vista", "racecar"):
        rows = [{"suite": suite, "env_id": ENV_IDS[suite], "reward": "paper" if suite == "vista" else "default",
                 "baseline": name, "episode": i, "seed": 1000 + i, "return": level + i, "steps": 100 + i,
                 "completion": 0.5, "distance_m": 20.0 if i else None, "terminal": "crash" if i % 2 else "time_limit"}
                for (s, name), level in BASELINE_LEVELS.items() if s == suite for i in range(episodes)]
        pd.DataFrame(rows, columns=list(COLUMNS)).to_csv(folder / f"{suite}.csv", index=False)
    return folder


def test_baselines_are_summarised_marked_and_kept_out_of_the_training_tables(runs_root: Path, tmp_path: Path) -> None:
    folder = _write_baselines(tmp_path / "baselines")
    out = tmp_path / "out"
    result = analyze(runs_root, out, FAST, figures=False, baselines_dir=folder)
    table = pd.read_csv(out / "tables" / "baselines.csv")
    assert list(zip(table.suite, table.baseline, strict=True)) == list(BASELINE_LEVELS)
    for row in table.itertuples():
        level = BASELINE_LEVELS[(row.suite, row.baseline)]
        assert row.return_mean == pytest.approx(level + 3.5) and row.ci_low < row.return_mean < row.ci_high
        assert (row.episodes, row.steps_mean, row.completion_mean) == (8, 103.5, 0.5)
        assert (row.share_crash, row.share_time_limit) == (0.5, 0.5)
    iqm = result.iqm.set_index(["suite", "config"])
    zero = iqm.loc[("vista", "baseline:zero")]
    assert zero.kind == "baseline" and zero["mean"] == pytest.approx(15.5) and zero.iqm == pytest.approx(15.5)
    assert (iqm.loc[("vista", "ppo-cnn"), "kind"], iqm.loc[("vista", "ppo-cnn"), "k"]) == ("trained", 20)
    assert "| baseline:scripted | baseline |" in (out / "tables" / "final_iqm.md").read_text()
    for name in ("table1", "improvement", "trend", "convergence", "driving"):
        frame = result.tables[name]
        assert not frame.astype(str).apply(lambda c: c.str.startswith("baseline")).any().any(), name
    assert not any(key.split("/")[1].startswith("baseline") for key in result.metrics)
    manifest = json.loads((out / "tables" / "manifest.json").read_text())
    assert {"name": "baselines", "files": ["baselines.csv", "baselines.md"]}.items() <= next(
        t for t in manifest["tables"] if t["name"] == "baselines").items()
    text = build_paper(out, tmp_path / "paper").read_text()
    assert "Zero-action and scripted baseline policies" in text and (tmp_path / "paper/tables/baselines.md").exists()
    assert "- Baselines, vista: mean return zero 15.5" in text and "scripted baseline (59.5)" in text  # figure 3


def test_without_baselines_nothing_changes(analysis) -> None:
    result, out = analysis
    assert "baselines" not in result.tables and not (out / "tables" / "baselines.csv").exists()
    assert set(result.iqm["kind"]) == {"trained"}
    manifest = json.loads((out / "tables" / "manifest.json").read_text())
    assert "baselines" not in [t["name"] for t in manifest["tables"]]


def test_bad_baseline_files_are_named(tmp_path: Path) -> None:
    from avlib.analysis.baselines import read_baselines

    folder = _write_baselines(tmp_path / "b")
    csv = folder / "vista.csv"
    df = _put_text(csv, "return", 2, "abc")
    with pytest.raises(RunsError, match=r"vista\.csv: column return row 3: 'abc' is not a finite number"):
        read_baselines(folder)
    df.drop(columns=["steps"]).to_csv(csv, index=False)
    with pytest.raises(RunsError, match=r"vista\.csv: missing column\(s\) steps"):
        read_baselines(folder)
    pd.read_csv(folder / "racecar.csv").to_csv(csv, index=False)
    with pytest.raises(RunsError, match=r"vista\.csv: column suite row 1: 'racecar' is not the file's suite 'vista'"):
        read_baselines(folder)
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no <suite>.csv"):
        read_baselines(tmp_path / "empty")


def test_analyze_command_takes_baselines_incomplete_and_suite_bars(runs_root: Path, tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str]) -> None:
    from avlib.commands import analyze as command

    parser = argparse.ArgumentParser()
    command.register(parser)
    args = parser.parse_args([str(runs_root), "--out", str(tmp_path / "out"), "--reps", "200", "--no-figures",
                              "--baselines", str(_write_baselines(tmp_path / "b")), "--bar", "racecar=20",
                              "--incomplete", "exclude"])
    assert args.func(args) == 0
    assert "3 trials x 40 episodes (3 complete)" in capsys.readouterr().out
    conv = pd.read_csv(tmp_path / "out" / "tables" / "convergence.csv").set_index("suite")["bar"]
    assert conv["racecar"] == 20.0 and (conv["vista"] == 100.0).all()
    assert (tmp_path / "out" / "tables" / "baselines.md").exists()
    with pytest.raises(SystemExit):
        parser.parse_args([str(runs_root), "--out", "x", "--bar", "20"])


# --- all-or-nothing outputs ------------------------------------------------------------------------------------


def test_analysis_leaves_no_stale_output_of_an_earlier_one(runs_root: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    analyze(runs_root, out, FAST)  # with figures and a racecar suite
    assert (out / "tables" / "curves_racecar.csv").exists() and (out / "figures").is_dir()
    (out / "notes.txt").write_text("mine")
    vista_only = tmp_path / "vista_runs"
    write_synthetic_runs(vista_only, episodes=40, seeds=(0, 1), configs={("vista", "ppo-cnn"): (5e-5, 100.0, 150.0)}, seed=1)
    result = analyze(vista_only, out, FAST, figures=False)
    assert not (out / "tables" / "curves_racecar.csv").exists() and not (out / "figures").exists()
    assert (out / "tables" / "curves_vista.csv").exists() and (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in out.iterdir()) == ["curves.csv", "metrics.json", "notes.txt", "tables"]
    assert list(result.table1["config"]) == ["ppo-cnn"]


@pytest.mark.parametrize(("code", "words"), [(28, "No space left on device"), (30, "Read-only file system")])
def test_a_failed_analysis_keeps_the_previous_outputs(runs_root: Path, tmp_path: Path, monkeypatch, capsys,
                                                      code: int, words: str) -> None:
    import os

    from avlib import cli

    out = tmp_path / "out"
    analyze(runs_root, out, FAST, figures=False)
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def fail(*args, **kwargs):
        raise OSError(code, words)

    monkeypatch.setattr(os, "replace", fail)  # every atomic write and every swap fails
    assert cli.main(["analyze", str(runs_root), "--out", str(out), "--no-figures", "--reps", "300"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and str(out) in err[0] and ".tmp" not in err[0], err
    monkeypatch.undo()
    assert {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
