"""Stage-time estimates before a stage has run: from ``bench/train_speed.csv`` rows, the protocol's first."""

from __future__ import annotations

import csv
from pathlib import Path

from avlib.estimate import bench_rate, estimate

FIELDS = ("env", "algo", "model", "impl", "precision", "schedule", "device", "steps_per_s")


def _table(path: Path, *rows: tuple) -> Path:
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(FIELDS)
        writer.writerows(rows)
    return path


def test_the_protocol_schedule_is_preferred_and_another_schedule_serves_where_it_is_missing(tmp_path: Path) -> None:
    table = _table(tmp_path / "train_speed.csv",
                   ("avlib/VistaLaneObstacle-v0", "ppo", "cnn", "avlib", "fp32", "steps", "cpu", "13.0"),
                   ("avlib/VistaLaneObstacle-v0", "ppo", "cnn", "avlib", "fp32", "protocol", "cpu", "12.1"),
                   ("avlib/VistaLaneObstacle-v0", "ppo", "cnn", "sb3", "fp32", "protocol", "cpu", "99.0"),
                   ("avlib/VistaLaneObstacle-v0", "sac", "cnn", "avlib", "fp32", "steps", "cpu", "0.262"),
                   ("avlib/VistaLaneObstacle-v0", "sac", "cnn", "sb3", "fp32", "steps", "cpu", "0.163"))
    assert bench_rate("avlib/VistaOvertake-v0", "ppo", "cnn", "fp32", "cpu", table) == (12.1, "avlib/VistaLaneObstacle-v0")
    assert bench_rate("avlib/VistaLaneObstacle-v0", "sac", "cnn", "fp32", "cpu", table) == (0.262,
                                                                                          "avlib/VistaLaneObstacle-v0")
    assert bench_rate("avlib/VistaLaneObstacle-v0", "td3", "cnn", "fp32", "cpu", table) is None
    assert bench_rate("avlib/VistaLaneObstacle-v0", "sac", "cnn", "bf16", "cpu", table) is None


def test_a_row_measured_with_set_values_gives_no_stage_estimate(tmp_path: Path) -> None:
    path = tmp_path / "train_speed.csv"
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow((*FIELDS, "settings"))
        writer.writerow(("avlib/VistaLaneObstacle-v0", "sac", "cnn", "avlib", "fp32", "steps", "cpu", "2.5",
                         "algos.sac.batch_size=64"))
        writer.writerow(("avlib/VistaLaneObstacle-v0", "td3", "cnn", "avlib", "fp32", "steps", "cpu", "0.4", ""))
    assert bench_rate("avlib/VistaLaneObstacle-v0", "sac", "cnn", "fp32", "cpu", path) is None
    assert bench_rate("avlib/VistaLaneObstacle-v0", "td3", "cnn", "fp32", "cpu", path) == (0.4,
                                                                                         "avlib/VistaLaneObstacle-v0")


def test_an_estimate_from_the_benchmark_names_its_source(tmp_path: Path, monkeypatch) -> None:
    import avlib.estimate as est

    table = _table(tmp_path / "train_speed.csv",
                   ("avlib/VistaLaneObstacle-v0", "sac", "cnn", "avlib", "fp32", "steps", "cpu", "0.25"))
    monkeypatch.setattr(est, "bench_rate", lambda *a: bench_rate(*a, table=table))
    guess = estimate(tmp_path / "runs", "vista_off_policy", "avlib/VistaLaneObstacle-v0", "sac", "cnn", "fp32", "cpu")
    assert guess.seconds_per_episode == 200 / 0.25
    assert guess.source == "bench/train_speed.csv 0.25 steps/s x 200 steps/episode"


def test_a_suite_with_its_own_algorithm_settings_says_its_figure_is_the_top_levels(tmp_path: Path, monkeypatch) -> None:
    """The benchmark measured the top-level settings: a suite overriding algos, models or protocol (the authors'
    protocol of suite vista) gets that rate named as such, and its own runs' figure once it has some."""
    import json

    import avlib.estimate as est

    table = _table(tmp_path / "train_speed.csv",
                   ("avlib/VistaLaneObstacle-v0", "a2c", "cnn", "avlib", "fp32", "protocol", "cpu", "80.0"))
    monkeypatch.setattr(est, "bench_rate", lambda *a: bench_rate(*a, table=table))
    args = ("avlib/VistaLaneObstacle-v0", "a2c", "cnn", "fp32", "cpu")
    assert estimate(tmp_path / "runs", "vista_text", *args).seconds_per_episode == 200 / 80.0
    own = estimate(tmp_path / "runs", "vista", *args, own_settings="algos, protocol")
    assert own.seconds_per_episode == 200 / 80.0
    assert own.source == ("bench/train_speed.csv 80.0 steps/s of the top-level settings, not the suite's own algos, "
                          "protocol x 200 steps/episode")
    run = tmp_path / "runs/vista/a2c-cnn/trial0"
    run.mkdir(parents=True)
    (run / "run.json").write_text(json.dumps({"episodes_done": 10, "timings": {"wall_s": 110.0}}))
    assert estimate(tmp_path / "runs", "vista", *args, own_settings="algos, protocol").seconds_per_episode == 11.0
