"""``avlib reproduce`` never replaces a committed run unless ``--restart`` names it (real DVC, git and runner, on
the small project of :mod:`reproduce_fixtures`)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from reproduce_fixtures import RUN, git, small_project

from avlib.reproduce import make_plan, reproduce

HOLDER = """
import pathlib, sys
from avlib import stage_lock
root, out, ready = sys.argv[1:]
with stage_lock.held(root, [pathlib.Path(out)]):
    pathlib.Path(ready).touch()
    sys.stdin.read()
"""
"""A process that holds one stage's outputs in DVC's lock until its standard input closes."""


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


def test_a_stage_another_process_trains_is_left_to_it_and_the_plan_still_prints(
        tmp_path: Path, capfd: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    """While a runner (or ``dvc repro``) holds a stage's outputs in DVC's lock, ``avlib reproduce --plan`` prints
    the plan with that stage named as another process's (DVC refused the whole ``dvc status`` with a traceback
    before), and a run leaves the stage to it and says so at the end."""
    root = small_project(tmp_path / "project")
    monkeypatch.chdir(root)
    slot1, ready = root / RUN.format(k=1), tmp_path / "ready"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(root), str(slot1), str(ready)], stdin=subprocess.PIPE)
    try:  # another process enters slot 1 in DVC's lock as the runner does (avlib.stage_lock), until its stdin closes
        for _ in range(300):
            if ready.exists() or holder.poll() is not None:
                break
            time.sleep(0.1)
        assert ready.exists(), "the holder process did not take the lock"
        plan = make_plan(root, 1)
        assert [s.name for s in plan.busy] == ["train_racecar@1"] and plan.training == [], plan
        assert reproduce(root, jobs=1, plan_only=True) == 0
        said = capfd.readouterr().out
        assert ", 1 being trained by another process;" in said, said
        assert f"trial1: another process is training it, left to it (pid {holder.pid}: " in said, said
        assert reproduce(root, jobs=1) == 0
        said = capfd.readouterr().out
    finally:
        holder.communicate(timeout=60)
    assert said.rstrip().endswith("1 stages left to the process training them: train_racecar@1\n  paper/ is not "
                                  "rebuilt while they train: once that process ends, run the same command again"), said
    assert not (root / "paper/README.md").exists()  # paper/ reads slot 1: not built while another process writes it
    assert not slot1.exists()  # not trained, nothing written in its place
    assert [s.name for s in make_plan(root, 1).training] == ["train_racecar@1"]  # the lock released: it trains
