"""A small DVC project for the tests of ``avlib reproduce``'s plan and runner: the real ``params.yaml`` and a
``dvc.yaml`` whose stages are shell commands of a second each (a trace stage, two Racecar trial slots, a paper
stage), as a git repository, so real DVC, git and the real runner run in seconds."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from pipeline_fixtures import BIN

from avlib import paths

RUN = "data/runs/racecar/a2c-resnet50/trial{k}"
SLOT = RUN.format(k="${item.trial}")
DVC_YAML = """stages:
  trace_prep:
    cmd: TRACE_CMD
    outs:
      - data/traces/synthetic
  train_racecar:
    matrix:
      trial: [0, 1]
    cmd:
      - mkdir -p SLOT
      - echo trained > SLOT/episodes.csv
      - "echo '{\\"status\\": \\"complete\\", \\"episodes_done\\": 500}' > SLOT/run.json"
    deps:
      - data/traces/synthetic
    outs:
      - SLOT:
          cache: false
  paper:
    cmd: mkdir -p paper && ls data/runs/racecar/a2c-resnet50 > paper/README.md
    deps:
      - data/runs
    outs:
      - paper/README.md:
          cache: false
""".replace("SLOT", SLOT)
COMMITTED = {"status": "interrupted", "episodes_done": 18, "timings": {"wall_s": 36.0}}
"""The committed run of trial slot 0: a partial run, as the Racecar runs on a fresh clone (2 s an episode, so
slot 1's 500 episodes are estimated at 17 min)."""


def git(root: Path, *args: str) -> str:
    """``git ARGS`` in ``root``; its stdout."""
    return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=root, check=True,
                          capture_output=True, text=True).stdout


TRACE_CMD = "echo recording-the-traces && mkdir -p data/traces/synthetic && echo t > data/traces/synthetic/t"


def small_project(root: Path, trace_cmd: str = TRACE_CMD, seconds_per_episode: float = 2.0) -> Path:
    """The project in ``root``: slot 0's run committed (18 episodes, no checkpoint), slot 1 never trained; the
    committed run's timings give the plan ``seconds_per_episode``."""
    root.mkdir(parents=True, exist_ok=True)
    shutil.copy2(paths.ROOT / "params.yaml", root / "params.yaml")
    (root / "dvc.yaml").write_text(DVC_YAML.replace("TRACE_CMD", json.dumps(trace_cmd)))
    run = root / RUN.format(k=0)
    run.mkdir(parents=True)
    (run / "episodes.csv").write_text("episode,train_return\n" + "".join(f"{i},1.0\n" for i in range(18)))
    (run / "run.json").write_text(json.dumps(dict(COMMITTED, timings={"wall_s": 18 * seconds_per_episode})))
    (root / ".gitignore").write_text("/data/traces\n/data/logs\n/data/checkpoints\n")
    git(root, "init", "-q")
    subprocess.run([str(BIN / "dvc"), "init", "-q"], cwd=root, check=True)
    git(root, "add", "-A")
    git(root, "commit", "-q", "-m", "committed run")
    return root
