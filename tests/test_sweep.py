"""``avlib sweep``: the training matrix as local processes or as Ray tasks on a real local Ray cluster.

The cluster is started by the test on 127.0.0.1 (``ray start --head`` and a second worker node, 1 CPU each) and
stopped at the end. In a copy of the smoke-profile project the pipeline fixture built, the run folders and
checkpoints of the three VISTA CNN configurations are deleted (six trials: the fastest, which keeps the test
inside CI's time); a local sweep is stopped with Ctrl-C; then the Ray sweep trains every stage left out of date
while its worker node is killed mid-trial. Its CSVs must equal those of the local run (timing columns aside), and
``dvc status`` must find every training stage up to date.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import pytest
from pipeline_fixtures import BIN, sh

from avlib.cli import main
from avlib.reproduce import selected

TIMING = ["wall_s", "train_s", "eval_s"]
RETRAINED = ("reinforce-cnn", "a2c-cnn", "ppo-cnn")  # vista_well_posed: train@exp5-*, exp6-*, exp7-*


@pytest.mark.parametrize(("pattern", "picked"), [
    ("train@exp1-2", True), ("train@*", True), ("vista/a2c-cnn", True), ("vista/a2c-cnn/", True),
    ("vista/a2c-cnn/trial2", True), ("vista/*-cnn/trial[23]", True), ("vista/a2c-cnn/trial3", False),
    ("vista/a2c", False), ("racecar/*", False), ("train@exp1", False),
])
def test_only_picks_stages_by_name_or_run(pattern: str, picked: bool) -> None:
    assert selected("train@exp1-2", "vista/a2c-cnn/trial2", [pattern]) is picked
    assert selected("train@exp1-2", "vista/a2c-cnn/trial2", None)


def test_a_trial_stopped_on_its_own_is_reported_as_interrupted_and_a_crash_as_failed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A SIGINT that reaches one trial (not the runner) checkpoints it, and its ``run.json`` says ``interrupted``:
    the runner says so and how to resume, and counts it apart from a trial that failed."""
    from avlib import config, paths
    from avlib.estimate import Estimate
    from avlib.executors import LocalExecutor
    from avlib.reproduce import Plan, Runner, TrainingStage

    def stage(name: str, script: str) -> TrainingStage:
        out = tmp_path / "data/runs/suite" / name / "trial0"
        return TrainingStage(name, [script.replace("OUT", str(out))], out, "suite", name, 0, "out of date", 3,
                             Estimate(None, "no measurement"))

    # What a trainer does on SIGINT: run.json says interrupted, then the stage's shell dies of the signal.
    stopped = stage("stopped", """mkdir -p OUT && echo '{"status": "interrupted", "episodes_done": 2}' > OUT/run.json"""
                               " && kill -INT $$")
    crashed = stage("crashed", """mkdir -p OUT && echo '{"status": "running", "episodes_done": 1}' > OUT/run.json"""
                               " && exit 3")
    plan = Plan([stopped, crashed], 0, config.load(paths.ROOT / "params.yaml"), 1, "cpu")
    runner = Runner(tmp_path, plan, 1, LocalExecutor(1))
    assert runner.train_all() == ["crashed"]
    assert runner.interrupted == ["stopped"]
    out = capsys.readouterr().out
    assert "[stopped] interrupted at episode 2 after" in out and "run the same command again to resume it" in out, out
    assert "[crashed] FAILED (exit 3)" in out and "[stopped] FAILED" not in out, out


@pytest.mark.parametrize(("argv", "says"), [
    (["--cpus-per-trial", "0"], "--cpus-per-trial 0 must be > 0"),
    (["--gpus-per-trial", "-1", "--backend", "ray"], "--gpus-per-trial -1"),
    (["--address", "127.0.0.1:6379"], "--address names a Ray cluster: use it with --backend ray"),
    (["--jobs", "0"], "--jobs 0 must be at least 1"),
])
def test_bad_sweep_options_get_one_line(argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", *argv, "--plan"]) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def _ctrl_c_reaches_it() -> None:
    """SIGINT handled by default in the child, even when this test itself runs with it ignored (in the background)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pids_of(needle: str) -> list[int]:
    """Processes whose command line contains ``needle``."""
    pids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            with contextlib.suppress(OSError):
                if needle in (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                    pids.append(int(proc.name))
    return pids


def _children(pid: int) -> list[int]:
    kids = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                if int((proc / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    kids.append(int(proc.name))
    return kids


def _tree(pid: int) -> list[int]:
    """``pid`` and all its descendants."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo.extend(_children(p))
    return out


def _command(pid: int) -> str:
    with contextlib.suppress(OSError):
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    return ""


@pytest.fixture
def ray_cluster() -> tuple[str, Path, dict[str, str]]:
    """A Ray cluster on 127.0.0.1: a head node and a worker node with 1 CPU each; stopped afterwards.
    Yields its address, its temporary folder (short: Ray's socket paths have a length limit) and the environment
    a client needs: Ray (2.61 on) requires a token for every cluster, here a fresh one in that folder."""
    pytest.importorskip("ray", reason="the optional Ray extra is not installed (make ray)")
    temp = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))
    port = _free_port()
    auth: dict[str, str] = {}
    if os.environ.get("RAY_AUTH_MODE", "token") == "token":  # a machine that turned the check off keeps it off
        token = temp / "auth_token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        auth = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN_PATH": str(token)}
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0", **auth)
    common = ["--node-ip-address", "127.0.0.1", "--num-cpus", "1", "--disable-usage-stats"]
    try:
        sh([str(BIN / "ray"), "start", "--head", "--port", str(port), "--temp-dir", str(temp),
            "--include-dashboard", "false", *common], temp, env, timeout=180)
        sh([str(BIN / "ray"), "start", "--address", f"127.0.0.1:{port}", *common], temp, env, timeout=180)
        yield f"127.0.0.1:{port}", temp, auth
    finally:
        subprocess.run([str(BIN / "ray"), "stop", "--force"], env=env, capture_output=True, timeout=180)
        assert not _pids_of(str(temp)), "the Ray cluster's processes outlived ray stop"
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
def test_a_cluster_without_its_token_is_one_line_saying_how_to_connect(
        ray_cluster: tuple[str, Path, dict[str, str]], tmp_path: Path) -> None:
    address, _, auth = ray_cluster
    if not auth:
        pytest.skip("RAY_AUTH_MODE is disabled here: no token to leave out")
    script = ("import sys\nfrom avlib.executors import RayExecutor\ntry:\n    RayExecutor(sys.argv[1], 1, 0)\n"
              "except ValueError as exc:\n    print(exc)\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_AUTH")}
    out = subprocess.run([sys.executable, "-c", script, address], env=dict(env, HOME=str(tmp_path)),
                         capture_output=True, text=True, timeout=180)
    line = out.stdout.strip()
    assert line.startswith(f"cannot connect to the Ray cluster at {address}: ") and "\n" not in line, out
    assert "RAY_AUTH_TOKEN_PATH" in line  # Ray's own words on where the token goes


def _episodes(runs: Path) -> dict[str, pd.DataFrame]:
    return {str(csv.relative_to(runs)): pd.read_csv(csv).drop(columns=TIMING)
            for csv in sorted(runs.glob("*/*/trial*/episodes.csv"))}


def _training_stages_changed(root: Path, env: dict[str, str]) -> set[str]:
    changed = set(re.findall(r"^(\S+):\s*$", sh([str(BIN / "dvc"), "status"], root, env), flags=re.M))
    return {s for s in changed if s.startswith("train_")}


@pytest.mark.slow
@pytest.mark.timeout(2400)
def test_a_ray_sweep_survives_a_killed_node_and_equals_the_local_run(
        repo: tuple[Path, dict[str, str]], ray_cluster: tuple[str, Path, dict[str, str]], tmp_path: Path) -> None:
    smoke, env = repo
    address, temp, auth = ray_cluster
    root = tmp_path / "sweep"
    shutil.copytree(smoke, root, symlinks=True, ignore=shutil.ignore_patterns("reference-runs"))
    retrained = [f"vista_well_posed/{config}/trial{seed}" for config in RETRAINED for seed in (0, 1)]
    for run in retrained:
        shutil.rmtree(root / "data/runs" / run)
        shutil.rmtree(root / "data/checkpoints" / run, ignore_errors=True)
    env = dict(env, AVLIB_ROOT=str(root), **auth)
    reference = _episodes(smoke / "reference-runs")
    assert len(reference) == 18  # 9 configurations x the smoke profile's 2 seeds
    assert {f"{run}/episodes.csv" for run in retrained} <= reference.keys()

    # Ctrl-C on a local sweep: it stops every trial and says how to go on; the Ray sweep below resumes it.
    local = subprocess.Popen([str(BIN / "avlib"), "sweep", "--backend", "local", "--jobs", "2", "--only",
                              "vista_well_posed/ppo-cnn"], cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, preexec_fn=_ctrl_c_reaches_it)
    seen = ""
    for line in local.stdout:  # type: ignore[union-attr]
        seen += line
        if "] started on " in line:
            time.sleep(2)
            local.send_signal(signal.SIGINT)
            break
    seen += local.communicate(timeout=300)[0]
    assert local.returncode == 130, seen[-3000:]
    assert "stopped; the checkpoints are kept" in seen, seen[-3000:]

    # A trial that fails by itself (its checkpoint's folder is a file) is reported once, and the others go on.
    blocker = root / "data/checkpoints/vista_well_posed/reinforce-cnn/trial0"
    blocker.parent.mkdir(parents=True, exist_ok=True)
    blocker.write_text("not a folder")

    # The stages left out of date, on Ray; the worker node (the raylet with socket raylet.1) is killed while it runs a trial.
    sweep = subprocess.Popen([str(BIN / "avlib"), "sweep", "--backend", "ray", "--address", address], cwd=root,
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    worker_raylets = [p for p in _pids_of(f"{temp}") if "raylet/raylet " in _command(p)
                      and "sockets/raylet.1" in _command(p)]
    assert len(worker_raylets) == 1, [_command(p) for p in _pids_of(str(temp))]
    raylet = worker_raylets[0]
    deadline, killed = time.monotonic() + 600, False
    while time.monotonic() < deadline and sweep.poll() is None:
        if any("papermill" in _command(p) for p in _tree(raylet)):
            time.sleep(3)  # into the trial
            for pid in reversed(_tree(raylet)):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            killed = True
            break
        time.sleep(0.2)
    out = ray_out = sweep.communicate(timeout=1800)[0]
    assert killed, "no trial ran on the worker node before the sweep ended:\n" + out[-3000:]
    assert sweep.returncode == 1, out[-5000:]
    assert "Ray tasks on 2 node(s)" in out, out[:3000]
    assert re.findall(r"\[(\S+)\] FAILED", out) == ["train@exp5-0"], out[-5000:]
    submitted = re.findall(r"\[(\S+)\] submitted:", out)
    assert sorted(submitted) == [f"train@exp{i}-{k}" for i in range(5, 8) for k in range(2)], out[:3000]
    assert out.count("] finished in ") == len(submitted) - 1, out[-5000:]  # all the others
    # With the cause fixed, the same command trains only the failed trial (on the head node: the other is gone).
    blocker.unlink()
    out = sh([str(BIN / "avlib"), "sweep", "--backend", "ray", "--address", address], root, env, timeout=900)
    assert "training 1 stages" in out and "[train@exp5-0] finished" in out, out[-3000:]

    # The trial that was running on the killed node started again, on the other node (the Ray sweep's console
    # lines: a stage's log starts afresh with each sweep, and the killed one may be the blocked trial, rerun above).
    nodes_of: dict[str, list[str]] = {}
    for stage, node in re.findall(r"^\[(\S+)\] started on .*, node (\w+)", ray_out, flags=re.M):
        nodes_of.setdefault(stage, []).append(node)
    restarted = {stage: nodes for stage, nodes in nodes_of.items() if len(nodes) >= 2}
    assert len(restarted) == 1, ray_out[-5000:]
    assert [len(set(nodes)) for nodes in restarted.values()] == [2], restarted

    # Same results as the local run, and DVC records every training stage as up to date.
    got = _episodes(root / "data/runs")
    assert got.keys() == reference.keys()
    for name, frame in reference.items():
        pd.testing.assert_frame_equal(got[name], frame, obj=name)
    assert _training_stages_changed(root, env) == set()


def test_bench_sweep_refuses_to_time_the_committed_profile(capsys: pytest.CaptureFixture[str]) -> None:
    """Timing deletes the profile copy's runs; on params.yaml's own profile that would be the committed ones."""
    from avlib import config, paths

    own = config.load(paths.ROOT / "params.yaml").profile
    assert main(["bench", "sweep", "--profile", own]) == 2
    err = capsys.readouterr().err
    assert "params.yaml's own profile" in err and len(err.strip().splitlines()) == 1, err


def test_a_trial_whose_kernel_did_not_start_runs_once_more_and_no_more(tmp_path: Path, capsys) -> None:
    """Two notebooks starting at once may pick one port, and one kernel never starts (Jupyter's ZMQError): nothing
    was trained, so the runner runs that stage once more. Any other failure, or a second such one, stays failed."""
    from avlib import config, paths
    from avlib.estimate import Estimate
    from avlib.executors import LocalExecutor
    from avlib.reproduce import Plan, Runner, TrainingStage

    def stage(name: str, message: str) -> TrainingStage:
        out = tmp_path / "data/runs/suite" / name / "trial0"
        tries = tmp_path / f"{name}.tries"
        script = f'echo x >> {tries} && echo "{message}" && exit 1'
        return TrainingStage(name, [script], out, "suite", name, 0, "out of date", 3, Estimate(None, "no measurement"))

    kernel = stage("kernel", "RuntimeError: Kernel didn't respond in 60 seconds")
    broken = stage("broken", "ValueError: data/traces/synthetic/road1: no such trace")
    plan = Plan([kernel, broken], 0, config.load(paths.ROOT / "params.yaml"), 1, "cpu")
    assert Runner(tmp_path, plan, 1, LocalExecutor(1)).train_all() == ["kernel", "broken"]
    assert (tmp_path / "kernel.tries").read_text().count("x") == 2  # once more, and no more
    assert (tmp_path / "broken.tries").read_text().count("x") == 1
    out = capsys.readouterr().out
    assert out.count("[kernel] its notebook's kernel did not start") == 1 and "[broken] its notebook's" not in out, out
