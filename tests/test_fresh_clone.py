"""A new user's first commands on a fresh clone (the ``clone`` fixture: the committed runs, no traces, no
checkpoints): the plan comes first, says what this machine is and what it leaves alone, and changes nothing."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
from pipeline_fixtures import BIN, sh

pytestmark = pytest.mark.slow


def test_the_plan_on_a_fresh_clone_needs_no_traces_and_keeps_the_committed_runs(
        clone: tuple[Path, dict[str, str]]) -> None:
    root, env = clone
    status = sh(["git", "status", "--porcelain"], root, env)
    out = sh([str(BIN / "avlib"), "reproduce", "--plan"], root, env, timeout=300)
    lines = out.splitlines()
    header = lines[0]
    assert header.startswith("profile paper: ") and "this machine: " in header, out[:2000]
    assert "vista_text/ppo-cnn trial0: 250 episodes" not in out  # a committed run never shows as a stage to train
    assert "racecar/a2c-resnet50 trial0: committed run (18 episodes, interrupted), out of date; kept (no checkpoint " \
           "here; `--restart` to train it again)" in out, out
    assert any(line.startswith("training: ") for line in lines), out[-3000:]
    assert not (root / "data/traces").exists()  # planning recorded nothing
    assert sh(["git", "status", "--porcelain"], root, env) == status  # planning changed no file


def test_ctrl_c_while_recording_the_traces_is_one_line_and_leaves_no_temporary_folder(
        clone: tuple[Path, dict[str, str]], tmp_path: Path) -> None:
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) while ``trace_prep`` writes its first
    trace: one line on the console, no temporary folder, and DVC's lock let go of."""
    source, env = clone
    root = tmp_path / "clone"
    shutil.copytree(source, root, symlinks=True)  # a copy of its own: the other tests' clone keeps no traces
    env = dict(env, AVLIB_ROOT=str(root))
    proc = subprocess.Popen([str(BIN / "avlib"), "reproduce"], cwd=root, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    traces = root / "data/traces/synthetic"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None and not any(traces.glob(".*.tmp")):
        time.sleep(0.1)
    try:
        assert proc.poll() is None and any(traces.glob(".*.tmp")), "no trace was being written"
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=180)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    assert err.splitlines() == ["avlib reproduce: stopped while recording the traces; nothing half-written is kept "
                                "(log: data/logs/trace_prep.log): run the same command again"], err
    assert "Traceback" not in out and out.rstrip().splitlines()[-1].startswith("recording the traces"), out[-2000:]
    assert not list((root / "data/traces").rglob("*.tmp"))
    locks = json.loads((root / ".dvc/tmp/rwlock").read_text() or "{}")
    assert not any(locks.values()), locks


def test_dvc_plots_draw_one_line_per_configuration_on_a_fresh_clone(clone: tuple[Path, dict[str, str]]) -> None:
    """``dvc plots show`` draws from the committed runs (no error, one line per configuration); its page folder
    and the analysis outputs stay out of git, except the small metrics file ``dvc metrics show`` reads."""
    root, env = clone
    shown = json.loads(subprocess.run([str(BIN / "dvc"), "plots", "show", "--json"], cwd=root, env=env,
                                      capture_output=True, text=True, check=True).stdout)
    assert not shown.get("errors"), shown.get("errors")
    (plot,) = shown["data"]["vista_text_eval_return"]
    assert {row["filename"].split("/")[0] for row in plot["content"]["data"]["values"]} == \
        {"reinforce-cnn", "a2c-cnn", "ppo-cnn", "a2c-vit", "ppo-vit"}
    ignored = subprocess.run(["git", "check-ignore", "dvc_plots/index.html", "data/analysis/tables/table1.csv",
                              "data/analysis/metrics.json"], cwd=root, capture_output=True, text=True).stdout
    assert ignored.split() == ["dvc_plots/index.html", "data/analysis/tables/table1.csv"]
