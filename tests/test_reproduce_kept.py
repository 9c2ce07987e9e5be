"""``avlib reproduce`` never replaces a committed run unless ``--restart`` names it (real DVC, git and runner, on
the small project of :mod:`reproduce_fixtures`)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from reproduce_fixtures import RUN, git, small_project

from avlib.reproduce import make_plan, reproduce


def test_a_committed_run_is_kept_unless_restart_names_it(tmp_path: Path, capfd: pytest.CaptureFixture[str],
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    root = small_project(tmp_path / "project")
    monkeypatch.chdir(root)  # as `make reproduce` runs it
    committed = (root / RUN.format(k=0) / "episodes.csv").read_bytes()
    assert reproduce(root, jobs=1) == 0
    out = capfd.readouterr().out
    assert git(root, "status", "--porcelain", "--", "data/runs") == "?? data/runs/racecar/a2c-resnet50/trial1/\n"
    assert (root / RUN.format(k=0) / "episodes.csv").read_bytes() == committed
    assert "trial0: committed run (18 episodes, interrupted), out of date; kept (no checkpoint here; `--restart` to " \
           "train it again)" in out, out
    assert "avlib reproduce --restart train_racecar@0" in out, out
    assert (root / RUN.format(k=1) / "episodes.csv").read_text() == "trained\n"  # the stage with no run trained
    assert (root / "paper/README.md").read_text() == "trial0\ntrial1\n"  # and the paper was built from both

    assert reproduce(root, jobs=1, restart=["racecar/a2c-resnet50/trial0"]) == 0
    assert (root / RUN.format(k=0) / "episodes.csv").read_text() == "trained\n"
    assert "--restart: trains from the start, replacing the 18 episodes" in capfd.readouterr().out

    # A fresh clone of this project: dvc.lock and the runs, no traces and no DVC cache. Stages whose only change is
    # the traces not being recorded yet are planned as up to date, before anything records them.
    shutil.rmtree(root / "data/traces")
    shutil.rmtree(root / ".dvc/cache")
    plan = make_plan(root, 1)
    assert (plan.up_to_date, plan.after_traces, plan.training, plan.kept) == (2, 2, [], [])
    assert not (root / "data/traces").exists()


def test_the_plan_comes_first_and_a_stage_longer_than_a_day_waits_for_yes(
        tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """The plan is printed before the traces are recorded (their output goes to a log); a stage estimated at more
    than a day of this machine is left untrained without ``--yes``, ``paper/`` is still built, and the closing
    lines say what was left and the command that trains it."""
    root = small_project(tmp_path / "project", seconds_per_episode=200.0)  # slot 1: 500 x 200 s, over a day
    monkeypatch.chdir(root)
    assert reproduce(root, jobs=1) == 0
    out = capfd.readouterr().out
    plan, traces = out.index("profile paper: 0 training stages to run, 1 only with --yes"), out.index("recording the")
    assert plan < traces and "this machine: " in out[:traces] and "training: ~27.8 h of one core" in out[:traces], out
    assert "recording-the-traces" not in out and "recording-the-traces" in (root / "data/logs/trace_prep.log").read_text()
    assert "longer than a day here: trains only with --yes" in out and not (root / RUN.format(k=1)).exists()
    assert out.rstrip().endswith("train them: make reproduce YES=1 (avlib reproduce --yes)"), out[-2000:]
    assert (root / "paper/README.md").read_text() == "trial0\n"
    assert "Running stage 'paper'" not in out and "Running stage 'paper'" in (root / "data/logs/paper.log").read_text()
    assert reproduce(root, jobs=1, yes=True) == 0
    assert (root / RUN.format(k=1) / "episodes.csv").read_text() == "trained\n"
