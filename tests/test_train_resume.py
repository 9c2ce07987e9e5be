"""A run killed with SIGKILL and restarted with ``--resume`` ends with the uninterrupted run's CSV."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from avlib import config
from avlib.train import checkpoint as ckpt
from avlib.train.records import TIME_COLUMNS

TESTS = Path(__file__).resolve().parent
EPISODES = 12
# ``avlib train`` through avlib.cli.main (its error handling included), with only this subcommand registered so
# the test does not depend on the other subcommands' modules.
ONLY_TRAIN = "import avlib.cli as c; c.COMMANDS = {'train': c.COMMANDS['train']}; raise SystemExit(c.main())"


def params_file(tmp_path: Path, checkpoint_every: int = 2, a2c_vector: str = "sync") -> Path:
    """A params file of small networks and short rollouts in ``tmp_path``."""
    params = config.load()
    params.models.cnn.head_hidden = 32
    params.algos.ppo.n_steps, params.algos.ppo.epochs, params.algos.ppo.minibatch_size = 8, 2, 4
    params.algos.a2c.vector, params.algos.a2c.n_steps = a2c_vector, 5
    params.algos.sac.buffer_size, params.algos.sac.learning_starts, params.algos.sac.batch_size = 30, 8, 8
    params.protocol.checkpoint_every = checkpoint_every
    path = tmp_path / "params.yaml"
    path.write_text(config.dump(params))
    return path


def command(out: Path, params: Path, resume: bool = False, algo: str = "ppo", episodes: int = EPISODES) -> list[str]:
    """``avlib train`` of a tiny-image-env run into ``out``, as a subprocess command line."""
    cmd = [sys.executable, "-c", ONLY_TRAIN, "train", "--env", "image_env:avlib-test/Image-v0", "--algo", algo,
           "--model", "cnn", "--seed", "3", "--episodes", str(episodes), "--out", str(out), "--params", str(params),
           "--device", "cpu", "--threads", "1", "--no-progress",
           "--env-kwargs", '{"height": 64, "width": 64, "max_steps": 16}']
    return cmd + (["--resume"] if resume else [])


def env() -> dict[str, str]:
    """The subprocess environment: ``tests/`` importable (the image env), hashing fixed."""
    return {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), os.environ.get("PYTHONPATH", "")]),
            "PYTHONHASHSEED": "0"}


def rows(path: Path) -> list[dict[str, str]]:
    """``episodes.csv``'s rows without the wall-clock columns."""
    with open(path, newline="") as fh:
        return [{k: v for k, v in r.items() if k not in TIME_COLUMNS} for r in csv.DictReader(fh)]


def lines(path: Path) -> int:
    """Lines in ``path`` (0 while it does not exist)."""
    try:
        return len(path.read_text().splitlines())
    except FileNotFoundError:
        return 0


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_sigkill_then_resume_matches_uninterrupted_run(tmp_path: Path, algo: str) -> None:
    """PPO carries a rollout across episodes; SAC a replay buffer (capacity 30: full and wrapped at the kill)."""
    params = params_file(tmp_path)
    full, killed = tmp_path / "full", tmp_path / "killed"
    subprocess.run(command(full, params, algo=algo), env=env(), check=True, capture_output=True, timeout=300)

    proc = subprocess.Popen(command(killed, params, algo=algo), env=env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    # Kill once two checkpoints (4 episodes) are on disk, mid-way through the next ones.
    while lines(killed / "episodes.csv") < 5 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    if proc.poll() is not None:
        pytest.fail(f"the run ended before it could be killed: {proc.stderr.read().decode()[-2000:]}")
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    partial = rows(killed / "episodes.csv")
    assert 4 <= len(partial) < EPISODES
    if algo == "sac":
        replay = ckpt.load(killed / "checkpoint.pt", torch.device("cpu"))["replay"]
        assert replay["frames_added"] > 30 and replay["oldest"] > 0

    done = subprocess.run(command(killed, params, resume=True, algo=algo), env=env(), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert rows(killed / "episodes.csv") == rows(full / "episodes.csv")
    assert len(rows(full / "episodes.csv")) == EPISODES


def test_cli_reports_bad_input_in_one_line(tmp_path: Path) -> None:
    params = params_file(tmp_path)
    cmd = command(tmp_path / "x", params)
    cmd[cmd.index("--model") + 1] = "mlp"
    out = subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert "--model 'mlp' is unknown" in out.stderr and "Traceback" not in out.stderr


def test_a_spec_written_before_a_task_setting_existed_reads_with_its_default() -> None:
    """A checkpoint from before a setting was added (here the fixed start) resumes as the setting's default, which
    is the behaviour it ran with: the settings check compares like with like."""
    from avlib.envs.vista.config import VistaEnvConfig
    from avlib.train import run_spec
    from avlib.train.spec import RunSpec

    spec = run_spec(config.load(), "avlib/VistaLaneObstacle-v0", "ppo", "cnn", 0, episodes=2)
    old = spec.to_data()
    del old["task"], old["env_kwargs"]["start_seed"]  # as written before tasks and fixed starts were settings
    back = RunSpec.from_data(old)
    assert back.task == "vista" and back.env_kwargs["start_seed"] == VistaEnvConfig().start_seed
    assert back.to_data() == spec.to_data()
