"""The trainer under faults and hostile files (issue 12 §2): nothing is lost, every failure is one line.

Covers a resume without its checkpoint, two writers on one folder, Ctrl-C (PPO, and A2C's async workers),
leftover temporary files, checkpoints that would import a module, are damaged or ask for a huge network,
portable trace paths, file modes under the umask, a full disk and a read-only folder.
"""

from __future__ import annotations

import json
import os
import resource
import shlex
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
import torch
from image_env import ENV_ID
from test_train import _one_thread, read_rows, spec_for  # noqa: F401 - _one_thread: the autouse fixture, here too
from test_train_resume import command, env, lines, params_file, rows

from avlib import io as avio
from avlib import paths
from avlib.envs import VISTA_OBSTACLE
from avlib.train import Trainer, train
from avlib.train import checkpoint as ckpt
from avlib.train.lock import NAME as LOCK_NAME
from avlib.train.lock import RunFolderBusy


def _trained(tmp_path: Path, episodes: int = 1) -> Path:
    out = tmp_path / "run"
    train(spec_for("ppo", "cnn", episodes=episodes), out, device="cpu", progress=False)
    return out


def _edit_checkpoint(out: Path, edit) -> None:
    """Rewrite ``out/checkpoint.pt`` with ``edit(state)`` applied (a damaged or hostile file)."""
    path = out / "checkpoint.pt"
    state = torch.load(path, weights_only=True)
    edit(state)
    torch.save(state, path)


def _one_line(text: str) -> str:
    found = [line for line in text.splitlines() if line.strip()]
    assert len(found) == 1, text
    assert "Traceback" not in text
    return found[0]


# --- data loss on resume, one writer per folder, leftovers ---------------------------------------------------------

def test_resume_without_its_checkpoint_refuses_and_keeps_the_csv(tmp_path: Path) -> None:
    out = _trained(tmp_path, episodes=2)
    before = (out / "episodes.csv").read_bytes()
    (out / "checkpoint.pt").unlink()
    with pytest.raises(ValueError, match=r"episodes.csv: holds 2 episodes but checkpoint.pt is missing.*move the run"):
        train(spec_for("ppo", "cnn", episodes=4), out, device="cpu", resume=True, progress=False)
    assert (out / "episodes.csv").read_bytes() == before


def test_a_second_writer_is_refused_and_a_stale_lock_taken_over(tmp_path: Path) -> None:
    out = tmp_path / "run"
    first = Trainer(spec_for("ppo", "cnn", episodes=1), out, device="cpu")
    assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
    with pytest.raises(RunFolderBusy, match=rf"another avlib train \(pid {os.getpid()}\) is writing this run folder"):
        Trainer(spec_for("ppo", "cnn", episodes=2), out, device="cpu", resume=True)
    first.run(progress=False)
    assert not (out / LOCK_NAME).exists()
    (out / LOCK_NAME).write_text("999999999\n")  # left by a killed run: its pid is gone, and so is its flock
    train(spec_for("ppo", "cnn", episodes=2), out, device="cpu", resume=True, progress=False)
    assert len(read_rows(out / "episodes.csv")) == 2


def test_two_cli_runs_into_one_folder_one_refuses(tmp_path: Path) -> None:
    params, out = params_file(tmp_path), tmp_path / "run"
    procs = [subprocess.Popen(command(out, params, episodes=6), env=env(), stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    assert sorted(rc for rc, _ in results) == [0, 2], results
    refusal = next(err for rc, err in results if rc == 2)
    assert "is writing this run folder" in _one_line(refusal) or "already holds a run" in refusal
    assert len(rows(out / "episodes.csv")) == 6


def test_leftover_temporaries_are_removed_on_the_next_start(tmp_path: Path) -> None:
    out = _trained(tmp_path)
    leftovers = [out / ".checkpoint.pt.k3j_x9a1.tmp", out / ".episodes.csv.abcd1234.tmp", out / ".run.json.zz99yy88.tmp"]
    for p in leftovers:
        p.write_bytes(b"half written")
    keep = out / "notes.tmp"
    keep.write_text("mine")
    train(spec_for("ppo", "cnn", episodes=2), out, device="cpu", resume=True, progress=False)
    assert not any(p.exists() for p in leftovers)
    assert keep.read_text() == "mine"


# --- Ctrl-C ---------------------------------------------------------------------------------------------------------

def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _interrupt(cmd: list[str], out: Path, after_rows: int) -> subprocess.CompletedProcess:
    """Start ``cmd`` in its own process group and Ctrl-C the group once ``episodes.csv`` has ``after_rows`` rows."""
    # As from a terminal: SIGINT at its default, even when this test itself runs where SIGINT is ignored (a
    # background job of a non-interactive shell ignores it, and an ignored signal is inherited).
    proc = subprocess.Popen(cmd, env=env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + 240
    while lines(out / "episodes.csv") < after_rows + 1 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)  # into the next episodes, past the checkpoint
    if proc.poll() is not None:
        pytest.fail(f"the run ended before Ctrl-C: {proc.stderr.read()[-2000:]}")
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the trainer and its workers alike
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # never leave a hung run behind
        proc.communicate()
        raise
    return subprocess.CompletedProcess(cmd, proc.returncode, "", err)


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_ctrl_c_checkpoints_marks_the_run_and_resumes_identically(tmp_path: Path, algo: str) -> None:
    """Between two checkpoints, so the trainer saves the last episode boundary it marked: for SAC, the replay
    buffer as it was there (capacity 30: it wraps within the run, so later steps overwrite what the mark holds)."""
    params = params_file(tmp_path, checkpoint_every=3)
    full, stopped = tmp_path / "full", tmp_path / "stopped"
    subprocess.run(command(full, params, episodes=9, algo=algo), env=env(), check=True, capture_output=True,
                   timeout=300)

    done = _interrupt(command(stopped, params, episodes=9, algo=algo), stopped, after_rows=3)
    assert done.returncode == 130
    line = _one_line(done.stderr)
    assert line.startswith("avlib train: interrupted; ") and " holds episode " in line
    resume = shlex.split(line.split("resume with: ", 1)[1])
    assert resume == ["avlib", *command(stopped, params, episodes=9, algo=algo)[3:], "--resume"]
    meta = json.loads((stopped / "run.json").read_text())
    state = ckpt.load(stopped / "checkpoint.pt", torch.device("cpu"))
    assert meta["status"] == "interrupted" and meta["episodes_done"] == state["episode"] >= 3
    assert len(rows(stopped / "episodes.csv")) == state["episode"]
    assert not (stopped / "train.lock").exists()

    subprocess.run(command(stopped, params, episodes=9, resume=True, algo=algo), env=env(), check=True,
                   capture_output=True, timeout=300)
    assert rows(stopped / "episodes.csv") == rows(full / "episodes.csv")


def test_ctrl_c_stops_a2c_async_workers_without_tracebacks(tmp_path: Path) -> None:
    params, out = params_file(tmp_path, checkpoint_every=1, a2c_vector="async"), tmp_path / "a2c"
    done = _interrupt(command(out, params, algo="a2c", episodes=200), out, after_rows=1)
    assert done.returncode == 130
    assert "BrokenPipeError" not in done.stderr
    assert "resume with: avlib train" in _one_line(done.stderr)
    assert json.loads((out / "run.json").read_text())["status"] == "interrupted"


# --- hostile and damaged checkpoints --------------------------------------------------------------------------------

def test_a_checkpoint_cannot_make_load_policy_import_a_module(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from avlib.rollout import load_policy

    marker = tmp_path / "imported"
    (tmp_path / "planted_module.py").write_text(f"open({str(marker)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = _trained(tmp_path)

    def plant(state: dict) -> None:
        state["spec"]["env_id"] = "planted_module:avlib/VistaLaneObstacle-v0"

    _edit_checkpoint(out, plant)
    with pytest.raises(ValueError, match=r"checkpoint.pt: spec.env_id 'planted_module:.*' is not an avlib environment"):
        load_policy(out)
    assert not marker.exists()


def _wrong_shape(state: dict) -> None:
    key = next(iter(state["policy"]))
    state["policy"][key] = torch.zeros(3)


DAMAGE = {
    "wrong tensor shape": (_wrong_shape, r"its weights do not fit the network its spec describes \(.*size mismatch"),
    "missing key": (lambda s: s.pop("optimizer"), r"key 'optimizer' is missing"),
    "lr is a mapping": (lambda s: s["spec"].update(lr={}), r"spec.lr: \{\} has the wrong type; expected a number"),
    "fractional budget": (lambda s: s["spec"].update(episodes=4.5), r"spec.episodes: 4.5 has the wrong type"),
    "fractional episode": (lambda s: s.update(episode=0.5), r"key 'episode' has the wrong type \(float\)"),
    "NaN weights": (lambda s: next(iter(s["policy"].values())).fill_(float("nan")),
                    r"'policy' holds NaN/inf values \(.+; the run diverged, or the file was edited\)"),
    "inf in the optimizer": (lambda s: next(iter(s["optimizer"]["state"].values()))["exp_avg"].fill_(float("inf")),
                             r"'optimizer' holds NaN/inf values \(state\.\d+\.exp_avg; "),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_checkpoint_gives_one_line_naming_the_file(tmp_path: Path, damage: str) -> None:
    from avlib.rollout import load_policy

    edit, message = DAMAGE[damage]
    out = _trained(tmp_path)
    _edit_checkpoint(out, edit)
    for load in (lambda: load_policy(out, env_id=ENV_ID),
                 lambda: Trainer(spec_for("ppo", "cnn", episodes=2), out, device="cpu", resume=True)):
        with pytest.raises(ValueError, match=message) as info:
            load()
        text = str(info.value)
        assert text.startswith(str(out / "checkpoint.pt")) and "\n" not in text
        assert text.endswith("move the run folder aside and train the run again")


def test_a_checkpoint_may_not_ask_for_a_huge_policy(tmp_path: Path) -> None:
    from avlib.rollout import load_policy

    out = _trained(tmp_path)

    def enlarge(state: dict) -> None:  # in range for params.yaml, yet ~115 M parameters (0.46 GB, more with Adam)
        state["spec"]["model"] = "vit"
        state["spec"]["model_config"] = {"patch_size": 16, "embed_dim": 1024, "depth": 9, "num_heads": 8,
                                         "mlp_ratio": 4.0, "head_hidden": 2048}

    _edit_checkpoint(out, enlarge)
    with pytest.raises(ValueError, match=r"checkpoint.pt: spec.model_config asks for a vit of [\d,]+ parameters, "
                                         r"above the limit of 100,000,000"):
        load_policy(out, env_id=ENV_ID)


# --- portability and file modes -------------------------------------------------------------------------------------

def test_trace_paths_are_stored_relative_to_the_project(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from avlib import config
    from avlib.train import run_spec
    from avlib.train.envs import resolved_env_kwargs

    params = config.load()
    inside = run_spec(params, VISTA_OBSTACLE, "ppo", "cnn", 0, episodes=1).env_kwargs
    assert inside["trace_paths"] == [f"data/traces/synthetic/{params.traces.hard_trace}"]
    assert resolved_env_kwargs(inside)["trace_paths"] == [str(paths.SYNTHETIC_TRACES / params.traces.hard_trace)]
    monkeypatch.chdir(tmp_path)
    outside = run_spec(params, VISTA_OBSTACLE, "ppo", "cnn", 0, episodes=1, traces=["mine"]).env_kwargs
    assert outside["trace_paths"] == [str(tmp_path / "mine")]


def test_load_policy_names_a_missing_trace(tmp_path: Path) -> None:
    from avlib.rollout import load_policy

    out = _trained(tmp_path)

    def move(state: dict) -> None:
        state["spec"]["env_id"] = VISTA_OBSTACLE
        state["spec"]["env_kwargs"] = {"trace_paths": ["data/traces/synthetic/no-such-trace"]}

    _edit_checkpoint(out, move)
    with pytest.raises(ValueError, match=rf"checkpoint.pt: the trace {paths.ROOT}/data/traces/synthetic/no-such-trace "
                                         r"of spec.env_kwargs.trace_paths is missing"):
        load_policy(out)


def test_run_outputs_follow_the_umask(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        out = _trained(tmp_path)
        avio.write_text(tmp_path / "plain.txt", "x")
    finally:
        os.umask(old)
    for path in [tmp_path / "plain.txt", *(out / n for n in ("checkpoint.pt", "episodes.csv", "run.json"))]:
        assert path.stat().st_mode & 0o777 == 0o644, path


# --- full disk, read-only folder ------------------------------------------------------------------------------------

def _file_size_limit(limit: int):
    def apply() -> None:  # in the child: writes past ``limit`` bytes fail with EFBIG, as on a full disk
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))
    return apply


def test_a_full_disk_during_the_checkpoint_gives_one_line_and_loses_nothing(tmp_path: Path) -> None:
    params, out = params_file(tmp_path, checkpoint_every=1), tmp_path / "run"
    subprocess.run(command(out, params, episodes=2), env=env(), check=True, capture_output=True, timeout=300)
    before = {n: (out / n).read_bytes() for n in ("checkpoint.pt", "episodes.csv")}
    done = subprocess.run(command(out, params, episodes=4, resume=True), env=env(), capture_output=True, text=True,
                          timeout=300, preexec_fn=_file_size_limit(len(before["checkpoint.pt"]) // 2))
    assert done.returncode == 2
    assert _one_line(done.stderr) == (f"avlib train: error: {out / 'checkpoint.pt'}: cannot write (File too large); "
                                      f"free disk space and run again (the previous checkpoint.pt, if any, is intact)")
    assert {n: (out / n).read_bytes() for n in before} == before
    assert sorted(p.name for p in out.iterdir()) == ["checkpoint.pt", "episodes.csv", "policy.safetensors", "run.json"]


def _read_only(folder: Path, cmd: list[str]) -> list[str]:
    """``cmd`` inside a private mount namespace in which ``folder`` is mounted read-only (the host is untouched)."""
    mount = f"mount --bind {shlex.quote(str(folder))} {shlex.quote(str(folder))} && " \
            f"mount -o remount,bind,ro {shlex.quote(str(folder))} && exec \"$@\""
    return ["unshare", "-rm", "sh", "-c", mount, "sh", *cmd]


def _can_mount_read_only(tmp_path: Path) -> bool:
    probe = tmp_path / "probe"
    probe.mkdir()
    if not shutil.which("unshare"):
        return False
    done = subprocess.run(_read_only(probe, ["sh", "-c", f"! touch {probe}/x"]), capture_output=True, timeout=30)
    return done.returncode == 0


@pytest.mark.parametrize("resume", [False, True])
def test_a_read_only_run_folder_gives_one_line_and_loses_nothing(tmp_path: Path, resume: bool) -> None:
    if not _can_mount_read_only(tmp_path):
        pytest.skip("needs unshare -rm to mount a read-only folder")
    params, out = params_file(tmp_path), tmp_path / "run"
    out.mkdir()
    if resume:
        subprocess.run(command(out, params, episodes=2), env=env(), check=True, capture_output=True, timeout=300)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    done = subprocess.run(_read_only(out, command(out, params, episodes=4, resume=resume)), env=env(),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert _one_line(done.stderr) == (f"avlib train: error: {out / LOCK_NAME}: cannot write (Read-only file system); "
                                      f"make {out} writable or choose another output folder")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
