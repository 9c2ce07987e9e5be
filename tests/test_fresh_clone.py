"""A new user's first commands on a fresh clone (the ``clone`` fixture: the committed runs, no traces, no
checkpoints): the plan comes first, says what this machine is and what it leaves alone, and changes nothing."""

from __future__ import annotations

from pathlib import Path

from pipeline_fixtures import BIN, sh


def test_the_plan_on_a_fresh_clone_needs_no_traces_and_keeps_the_committed_runs(
        clone: tuple[Path, dict[str, str]]) -> None:
    root, env = clone
    out = sh([str(BIN / "avlib"), "reproduce", "--plan"], root, env, timeout=300)
    lines = out.splitlines()
    header = lines[0]
    assert header.startswith("profile paper: ") and "this machine: " in header, out[:2000]
    assert "of them once trace_prep records the traces" in header, header  # the committed VISTA runs
    assert "vista/ppo-cnn trial0: 250 episodes" not in out  # ... do not show as stages to train
    assert "racecar/a2c-resnet50 trial0: committed run (18 episodes, interrupted), out of date; kept (no checkpoint " \
           "here; `--restart` to train it again)" in out, out
    assert any(line.startswith("training: ") for line in lines), out[-3000:]
    assert not (root / "data/traces").exists()  # planning recorded nothing
    assert sh(["git", "status", "--porcelain"], root, env) == ""
