"""Hostile inputs of issue 32, each at small scale: one clear line and nothing lost, never a traceback.

Each case was once a traceback, lost data or a silently wrong result; these tests keep it fixed.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from cli_errors import one_line_error
from pipeline_fixtures import BIN, sh

from avlib import cli, paths, project_lock
from avlib.estimate import Estimate
from avlib.executors import LocalExecutor
from avlib.reproduce import Plan, Runner, TrainingStage

REPO = Path(__file__).resolve().parents[1]


# --- a damaged dvc.lock -----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bare_pipeline(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The project's pipeline and parameters in a DVC project of their own (no data)."""
    root = tmp_path_factory.mktemp("bare") / "project"
    root.mkdir()
    for name in ("dvc.yaml", "params.yaml"):
        shutil.copy(REPO / name, root / name)
    sh([str(BIN / "dvc"), "init", "--no-scm", "-q"], root, {"PATH": f"{BIN}:/usr/bin:/bin", "HOME": str(root.parent)})
    return root


@pytest.fixture
def pipeline(bare_pipeline: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A fresh copy of :func:`bare_pipeline`, as the CLI's root."""
    root = tmp_path / "project"
    shutil.copytree(bare_pipeline, root)
    for name in ("RUNS", "CHECKPOINTS", "ROOT"):  # ROOT last: the others are placed relative to it
        monkeypatch.setattr(paths, name, root / getattr(paths, name).relative_to(paths.ROOT))
    monkeypatch.chdir(root)
    return root


def _damage(lock: Path, how: str) -> None:
    text = (REPO / "dvc.lock").read_text()
    if how == "empty":
        lock.write_text("")
    elif how == "cut":  # a write stopped mid-entry
        lock.write_text(text[: text.index("md5:", len(text) // 2) + 2])
    elif how == "garbage":
        lock.write_text("schema: '2.0'\nstages: {train: [1, 2\n")
    elif how == "not-a-lock":
        lock.write_text("schema: '2.0'\nstages:\n  train: 3\n")
    elif how == "binary":
        lock.write_bytes(b"\xff\xfe\x00garbage")
    elif how == "unreadable":
        lock.mkdir()


@pytest.mark.parametrize(("argv", "how"), [
    *[(["reproduce", "--plan"], how) for how in ("empty", "cut", "garbage", "not-a-lock", "binary", "unreadable")],
    (["reproduce"], "empty"), (["reproduce", "--no-training"], "cut"), (["sweep"], "garbage"),
    (["sweep", "--plan"], "empty")], ids=lambda v: v if isinstance(v, str) else " ".join(v))
def test_a_damaged_lock_is_one_line_saying_how_to_recover(pipeline: Path, capsys: pytest.CaptureFixture,
                                                           argv: list[str], how: str) -> None:
    """0 bytes (a write killed at its start), cut mid-entry, unparsable, not a lock, unreadable: the plan, the
    runner and the sweep each say so in one line, with the way back."""
    _damage(pipeline / "dvc.lock", how)
    line = one_line_error(argv, capsys)
    assert f"{pipeline / 'dvc.lock'}: " in line
    assert "`git checkout dvc.lock`, then run `avlib reproduce`" in line


# --- two runners at once ----------------------------------------------------------------------------------------

SLOW_STAGES = """stages:
  trace_prep:
    cmd: sleep 60 && mkdir -p data/traces/synthetic
    outs: [data/traces/synthetic]
  make:
    foreach: [a, b]
    do:
      cmd: for i in $(seq 300); do [ -f hold ] || break; sleep 0.1; done; mkdir -p out/${item} && echo ${item} > out/${item}/v
      outs:
        - out/${item}:
            cache: false
"""


def _wait_for(predicate, what: str, timeout: float = 120.0) -> None:
    """Wait until ``predicate()`` holds. The generous default is for a loaded machine: a runner's start (imports,
    its plan's ``dvc status``) is slow beside trainings; a wait that times out fails the test, a long one does not."""
    deadline = time.monotonic() + timeout
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _start(cmd: list[str], root: Path) -> subprocess.Popen:
    env = dict(os.environ, AVLIB_ROOT=str(root), PYTHONPATH=str(REPO), PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}")
    return subprocess.Popen(cmd, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def _kill(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()


def test_a_second_runner_is_refused_naming_the_first(pipeline: Path, capsys: pytest.CaptureFixture) -> None:
    """A real ``avlib reproduce`` at work (in its trace_prep here): a second ``reproduce`` or ``sweep`` is refused
    in one line naming the first's pid and command; once the first is killed, its lock is free again."""
    (pipeline / "dvc.yaml").write_text(SLOW_STAGES)
    first = _start([sys.executable, "-m", "avlib", "reproduce", "--jobs", "1"], pipeline)
    try:
        lock = pipeline / project_lock.FOLDER / "train.lock"
        _wait_for(lambda: "reproduce" in (lock.read_text() if lock.exists() else ""), "the first runner's lock")
        _wait_for(lambda: (pipeline / ".dvc" / "tmp" / "rwlock").exists(), "the first runner's dvc repro")
        for argv in (["reproduce", "--only", "make@a"], ["sweep"]):
            line = one_line_error(argv, capsys)
            assert f"another runner is at work in this project (pid {first.pid}: avlib reproduce --jobs 1)" in line
        assert first.poll() is None  # the first goes on
    finally:
        _kill(first)
    with project_lock.held(pipeline):  # a killed holder's lock is taken over
        pass


@pytest.fixture
def slow_project(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """A DVC project (no git) of two quick stages, both recorded, then ``make@a`` put out of date."""
    root = tmp_path / "slow"
    root.mkdir()
    env = {"PATH": f"{BIN}:/usr/bin:/bin", "HOME": str(tmp_path), "DVC_NO_ANALYTICS": "1"}
    (root / "dvc.yaml").write_text(SLOW_STAGES)
    sh([str(BIN / "dvc"), "init", "--no-scm", "-q"], root, env)
    sh([str(BIN / "dvc"), "repro", "-q", "make@a", "make@b"], root, env)
    (root / "out" / "a" / "v").write_text("edited\n")  # make@a out of date
    return root, env


def _runner(root: Path, name: str) -> Runner:
    out = root / "out" / name.split("@")[1]
    cmd = [f"for i in $(seq 300); do [ -f {root}/hold ] || break; sleep 0.1; done; mkdir -p {out} && echo runner > {out}/v"]
    stage = TrainingStage(name, cmd, out, "suite", "cfg", 0, "out of date", 1, Estimate(1.0, "test"))
    return Runner(root, Plan([stage], 0, None, 1, "cpu"), 1, LocalExecutor(1))  # type: ignore[arg-type]


def test_the_runner_refuses_a_stage_dvc_repro_is_running(slow_project: tuple[Path, dict[str, str]],
                                                         capsys: pytest.CaptureFixture) -> None:
    root, env = slow_project
    (root / "hold").touch()  # the stage runs until the test removes it (30 s at most)
    dvc = subprocess.Popen([str(BIN / "dvc"), "repro", "-q", "make@a"], cwd=root, env=env, start_new_session=True)
    try:
        rwlock = root / ".dvc" / "tmp" / "rwlock"
        _wait_for(lambda: str(root / "out" / "a") in (rwlock.read_text() if rwlock.exists() else ""), "dvc repro")
        assert _runner(root, "make@a").train_all() == ["make@a"]
        (root / "hold").unlink()
        assert dvc.wait(timeout=60) == 0
    finally:
        (root / "hold").unlink(missing_ok=True)
        _kill(dvc)
    said = capsys.readouterr().out
    assert f"[make@a] {root / 'out' / 'a'}: another process is running this stage (pid {dvc.pid}: " in said, said
    assert (root / "out" / "a" / "v").read_text() == "a\n"  # dvc repro's output, not removed by the runner


def test_dvc_repro_refuses_a_stage_the_runner_is_running(slow_project: tuple[Path, dict[str, str]]) -> None:
    root, env = slow_project
    (root / "hold").touch()  # the runner's stage runs until the test removes it (30 s at most)
    runner = threading.Thread(target=_runner(root, "make@a").train_all)
    runner.start()
    try:
        rwlock = root / ".dvc" / "tmp" / "rwlock"
        _wait_for(lambda: str(root / "out" / "a") in (rwlock.read_text() if rwlock.exists() else ""), "the runner")
        result = subprocess.run([str(BIN / "dvc"), "repro", "make@a"], cwd=root, env=env, capture_output=True,
                                text=True)
    finally:
        (root / "hold").unlink()
        runner.join()
    assert result.returncode != 0 and f"(PID {os.getpid()})" in result.stderr, result.stderr
    assert (root / "out" / "a" / "v").read_text() == "runner\n"  # the runner's stage, trained once, kept
    assert "make@a" not in sh([str(BIN / "dvc"), "status"], root, env)  # and recorded


# --- a stage failing inside papermill ---------------------------------------------------------------------------

FAILING_NOTEBOOK = {
    "cells": [{"cell_type": "code", "execution_count": None, "id": "c1", "metadata": {}, "outputs": [],
               "source": "print('reading the runs')"},
              {"cell_type": "code", "execution_count": None, "id": "c2", "metadata": {}, "outputs": [],
               "source": "class RunsError(ValueError):\n    pass\n\ndef check():\n    raise RunsError("
                         "\"data/runs/x/episodes.csv: column eval_return row 1: 'abc' is not a finite number\")\n\n"
                         "check()"}],
    "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"}},
    "nbformat": 4, "nbformat_minor": 5}


def test_a_stage_failing_in_papermill_shows_its_error_line_and_the_log(tmp_path: Path,
                                                                       capfd: pytest.CaptureFixture) -> None:
    """``dvc repro`` of a notebook stage that raises: the console has the notebook's one error line, DVC's line
    and the log's path, not papermill's and IPython's tracebacks (which the log keeps)."""
    import json

    from avlib.runner import child_env, dvc_repro, follow

    root = tmp_path / "nb"
    root.mkdir()
    (root / "fail.ipynb").write_text(json.dumps(FAILING_NOTEBOOK))
    (root / "dvc.yaml").write_text("stages:\n  analysis:\n    cmd: papermill --no-progress-bar --log-output "
                                   "fail.ipynb out.ipynb\n    deps: [fail.ipynb]\n    outs: [out.ipynb]\n")
    sh([str(BIN / "dvc"), "init", "--no-scm", "-q"], root, {"PATH": f"{BIN}:/usr/bin:/bin", "HOME": str(tmp_path)})
    assert dvc_repro(root, child_env(root, 1), "analysis") != 0
    console = capfd.readouterr()
    shown = [line for line in (console.out + console.err).splitlines() if line.strip()]
    assert "RunsError: data/runs/x/episodes.csv: column eval_return row 1: 'abc' is not a finite number" in shown
    assert f"full output: {root / 'data' / 'logs' / 'dvc-repro.log'}" in shown
    assert not [line for line in shown if "Traceback" in line or line.startswith((" ", "-", "Cell In"))], shown
    assert len(shown) <= 6, shown  # DVC's "Running stage" and command, the cell's print, the error, DVC's, the log
    log = root / "data" / "logs" / "dvc-repro.log"
    assert "Traceback (most recent call last)" in log.read_text()

    said: list[str] = []  # the same output as a training stage's log, which the runner follows
    done = threading.Event()
    done.set()
    follow(SimpleNamespace(name="train_x"), log, done, said.append)  # type: ignore[arg-type]
    assert said == ["[train_x] RunsError: data/runs/x/episodes.csv: column eval_return row 1: 'abc' is not a finite "
                    "number"], said


# --- deeply nested YAML -----------------------------------------------------------------------------------------


def test_deeply_nested_params_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bomb = tmp_path / "params.yaml"
    bomb.write_text("profile: smoke\nprotocol: " + "[" * 1000 + "]" * 1000 + "\n")
    line = one_line_error(["params", "check", str(bomb)], capsys)
    assert f"{bomb} line 2: not valid YAML (nested more than 32 levels deep)" in line


def test_a_deeply_nested_scene_description_is_one_line(tmp_path: Path) -> None:
    from avlib.envs.racecar.scene_folder import SceneFolderError, read_spec

    folder = tmp_path / "track"
    folder.mkdir()
    (folder / "track.yml").write_text("map:\n  origin: " + "[" * 1000 + "]" * 1000 + "\n")
    with pytest.raises(SceneFolderError, match=r"track\.yml: not valid YAML \(nested more than 32 levels deep"):
        read_spec(folder)


# --- avlib train options ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("option", "value", "says"), [
    ("--threads", "0", "--threads: 0 is out of range [1, 256]"),
    ("--seed", str(2**64 + 1), "--seed: 18446744073709551617 is out of range [0, 2147483647]"),
    ("--seed", "-1", "--seed: -1 is out of range [0, 2147483647]"),
    ("--lr", "nan", "--lr: nan is out of range (0.0, 1.0]"),
    ("--lr", "0", "--lr: 0.0 is out of range (0.0, 1.0]"),
])
def test_train_options_are_checked_before_any_set_up(tmp_path: Path, capsys: pytest.CaptureFixture, option: str,
                                                     value: str, says: str) -> None:
    argv = ["train", "--env", "avlib/RacecarLane-v0", "--algo", "ppo", "--model", "cnn", "--seed", "0",
            "--episodes", "1", "--out", str(tmp_path / "run"), option, value]
    started = time.monotonic()
    line = one_line_error(argv, capsys)
    assert says in line and time.monotonic() - started < 2.0, line
    assert not (tmp_path / "run").exists()


# --- episodes.csv values the analysis would take silently -------------------------------------------------------


def _runs(root: Path, first_episode: tuple[int, int] = (1, 1)) -> list[Path]:
    """Two trials of one configuration, three episodes each, as the trainer writes them."""
    import csv

    from avlib.analysis.load import REQUIRED_COLUMNS

    made = []
    for trial, first in enumerate(first_episode):
        run = root / "vista" / "ppo-cnn" / f"trial{trial}"
        run.mkdir(parents=True)
        with (run / "episodes.csv").open("w", newline="") as fh:
            writer = csv.DictWriter(fh, REQUIRED_COLUMNS)
            writer.writeheader()
            for i in range(3):
                writer.writerow({"episode": first + i, "train_return": 1.0, "train_steps": 10, "eval_return": 2.0 + i,
                                 "eval_steps": 12, "eval_completion": 0.1 * i, "eval_terminal": "out_of_lane",
                                 "env_steps": 10 * (i + 1), "wall_s": 1.0})
        made.append(run / "episodes.csv")
    return made


@pytest.mark.parametrize(("column", "row", "value", "says"), [
    ("episode", 2, "2.5", "column episode row 2: 2.5 is not a whole number"),
    ("eval_return", 1, "1e308", "column eval_return row 1: 1e+308 is outside [-1e+06, 1e+06]"),
    ("eval_completion", 3, "7.5", "column eval_completion row 3: 7.5 is outside [0, 1]"),
    ("eval_steps", 1, "-4", "column eval_steps row 1: -4 is outside [0, 1e+09]"),
    ("eval_terminal", 2, "exploded", "column eval_terminal row 2: 'exploded' is not a terminal cause"),
])
def test_an_impossible_episode_value_is_one_line_naming_file_row_and_column(tmp_path: Path, column: str, row: int,
                                                                          value: str, says: str) -> None:
    import pandas as pd

    from avlib.analysis.load import RunsError, load_runs

    csv = _runs(tmp_path)[1]
    df = pd.read_csv(csv, dtype=str, keep_default_na=False)
    df.loc[row - 1, column] = value
    df.to_csv(csv, index=False)
    with pytest.raises(RunsError) as info:
        load_runs(tmp_path)
    assert str(info.value).startswith(f"{csv}: {says}") and "\n" not in str(info.value), str(info.value)


def test_runs_numbered_from_different_episodes_are_refused(tmp_path: Path) -> None:
    from avlib.analysis.load import RunsError, load_runs

    csv = _runs(tmp_path, first_episode=(1, 0))[1]
    with pytest.raises(RunsError, match=rf"^{csv}: starts at episode 0, .*trial0 at episode 1; number every run"):
        load_runs(tmp_path)


def test_the_terminal_causes_are_those_the_environments_record() -> None:
    from avlib.analysis.load import TERMINAL_CAUSES
    from avlib.envs.vista import overtake, reward

    assert set(reward.FAILURES) | set(overtake.FAILURES) | {"route_end", "passed"} <= set(TERMINAL_CAUSES)
    source = (REPO / "avlib" / "envs" / "racecar" / "env.py").read_text()
    assert set(re.findall(r'terminal = "(\w+)"', source)) <= set(TERMINAL_CAUSES)


# --- a trace no run can drive -----------------------------------------------------------------------------------


def test_traces_check_refuses_a_trace_train_cannot_drive(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """Too slow everywhere (no frame above 2.5 m/s): ``check`` says what ``train`` and ``bench env`` say."""
    from vista_fixtures import write_tiny_trace

    slow = tmp_path / "slow"
    write_tiny_trace(slow, speed=1.0)
    line = one_line_error(["traces", "check", str(slow)], capsys)
    assert f"{slow}: no good frames (speed > 2.5 m/s, labels); the trace cannot be driven" in line


# --- --only patterns that pick nothing --------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [["reproduce", "--plan"], ["sweep", "--backend", "local", "--plan"]], ids=" ".join)
def test_an_only_pattern_that_picks_nothing_is_one_line(pipeline: Path, capsys: pytest.CaptureFixture,
                                                        argv: list[str]) -> None:
    line = one_line_error([*argv, "--only", "vista/ppo-cnn", "vsta/ppo-cnn*"], capsys)
    assert "--only 'vsta/ppo-cnn*' picks no training stage; did you mean vista/ppo-cnn" in line


def test_only_patterns_pick_by_name_or_run() -> None:
    from avlib.stage_patterns import require_matches

    stages = [("train_vista@exp0-1", "vista/ppo-cnn/trial1"), ("train_racecar@exp0-0", "racecar/ppo-cnn/trial0")]
    require_matches(["train_vista@*", "racecar/ppo-cnn", "vista/ppo-cnn/trial1", "*trial0"], stages)
    with pytest.raises(ValueError, match=r"--only 'train_vist@exp0-1' picks no training stage; did you mean "
                                         r"train_vista@exp0-1"):
        require_matches(["train_vist@exp0-1"], stages)


# --- folders that are not what a command needs ------------------------------------------------------------------


def test_resume_of_a_folder_that_does_not_exist_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    argv = ["train", "--env", "avlib/RacecarLane-v0", "--algo", "ppo", "--model", "cnn", "--seed", "0",
            "--episodes", "1", "--out", str(tmp_path / "typo"), "--resume"]
    line = one_line_error(argv, capsys)
    assert f"{tmp_path / 'typo'}: no such run folder to resume; check --out, or drop --resume" in line
    assert not (tmp_path / "typo").exists()


def test_bench_transfer_says_what_a_folder_is_not(tmp_path: Path) -> None:
    from avlib.bench.transfer import checkpoint

    with pytest.raises(FileNotFoundError, match=r"missing: no such run folder"):
        checkpoint(tmp_path / "missing")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("x\n")
    with pytest.raises(ValueError, match=r"notes: is not a run folder \(no run.json, episodes.csv or checkpoint\)"):
        checkpoint(tmp_path / "notes")


# --- avlib analyze without --params -----------------------------------------------------------------------------


def test_analyze_reads_params_yaml_by_default(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A suite only params.yaml gives a bar (vista_overtake): found without --params."""
    runs = tmp_path / "runs"
    for csv in _runs(runs):
        target = runs / "vista_overtake" / csv.parent.relative_to(runs / "vista")
        target.parent.mkdir(parents=True, exist_ok=True)
        csv.parent.rename(target)
    assert cli.main(["analyze", str(runs), "--out", str(tmp_path / "out"), "--no-figures", "--reps", "100"]) == 0
    assert "analyzed 2 runs of 1 configurations" in capsys.readouterr().out


def test_analyze_names_a_suite_without_a_bar(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    runs = tmp_path / "runs"
    for csv in _runs(runs):
        target = runs / "unheard_of" / csv.parent.relative_to(runs / "vista")
        target.parent.mkdir(parents=True, exist_ok=True)
        csv.parent.rename(target)
    line = one_line_error(["analyze", str(runs), "--out", str(tmp_path / "out"), "--no-figures", "--reps", "100"],
                          capsys)
    assert f"{runs}: convergence bar: none for suite 'unheard_of'" in line
    assert not (tmp_path / "out").exists()


# --- a Ray sweep's plan -----------------------------------------------------------------------------------------


def test_a_ray_sweep_plan_starts_no_ray(pipeline: Path, capsys: pytest.CaptureFixture,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    """Only a plan: no Ray instance (its session folder, its token), and the count of trials this machine fits."""
    import tempfile

    ray = pytest.importorskip("ray")
    short = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # Ray's socket paths must stay short
    monkeypatch.setenv("RAY_TMPDIR", str(short))  # where a Ray instance started here keeps its session
    try:
        assert cli.main(["sweep", "--backend", "ray", "--cpus-per-trial", "1", "--plan"]) == 0
    finally:
        ray.shutdown()
        started = list(short.iterdir())
        shutil.rmtree(short, ignore_errors=True)
    assert not started, started
    assert f"{os.cpu_count()} at once on" in capsys.readouterr().out


# --- an unknown profile -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [["reproduce", "--plan"], ["reproduce"], ["sweep", "--plan"]], ids=" ".join)
def test_an_unknown_profile_copies_nothing(pipeline: Path, capsys: pytest.CaptureFixture, argv: list[str]) -> None:
    subprocess.run(["git", "init", "-q"], cwd=pipeline, check=True)  # a project a profile copy can be made of
    line = one_line_error([*argv, "--profile", "nosuch"], capsys)
    assert "profile: 'nosuch' is not defined; choose one of paper, quick, smoke" in line
    assert not (pipeline / "build").exists()


# --- a refused run ----------------------------------------------------------------------------------------------


def test_a_refused_run_leaves_no_empty_folder(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """A replay buffer larger than this machine's memory is refused before training: no run folder is left."""
    from image_env import ENV_ID

    from avlib import config

    params = config.Params()
    params.algos.sac.buffer_size = 10_000_000  # of 64x64 frames: ~120 GB
    (tmp_path / "params.yaml").write_text(config.dump(params))
    out = tmp_path / "new" / "run"
    line = one_line_error(["train", "--env", ENV_ID, "--algo", "sac", "--model", "cnn", "--seed", "0", "--episodes",
                           "1", "--out", str(out), "--params", str(tmp_path / "params.yaml"), "--device", "cpu",
                           "--env-kwargs", '{"height": 64, "width": 64, "max_steps": 16}'], capsys)
    assert "algos.sac.buffer_size 10000000: a replay buffer of" in line
    assert not out.exists()
