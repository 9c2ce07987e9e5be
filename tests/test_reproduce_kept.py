"""``avlib reproduce`` never replaces a committed run unless ``--restart`` names it (real DVC, git and runner, on
the small project of :mod:`reproduce_fixtures`)."""

from __future__ import annotations

from pathlib import Path

import pytest
from reproduce_fixtures import RUN, git, small_project

from avlib.reproduce import reproduce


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
