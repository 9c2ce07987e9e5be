"""The command line: help lists every subcommand, and `avlib params check` exits 2 naming the bad key."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from avlib import cli, paths

AVLIB = [sys.executable, "-m", "avlib"]


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*AVLIB, *args], capture_output=True, text=True, timeout=120)


def test_help_lists_every_subcommand() -> None:
    result = run("--help")
    assert result.returncode == 0
    for name in ("traces", "train", "bench", "analyze", "params"):
        assert name in result.stdout


@pytest.mark.parametrize("command", [*cli.COMMANDS, "bench env", "bench train", "bench learning", "bench fidelity",
                                     "bench ablation", "params check"])
def test_each_subcommand_has_help(command: str) -> None:
    with pytest.raises(SystemExit) as done:
        cli.main([*command.split(), "--help"])
    assert done.value.code == 0


def test_params_check_accepts_the_repository_file() -> None:
    result = run("params", "check")
    assert result.returncode == 0, result.stderr
    assert "ok" in result.stdout


@pytest.mark.parametrize(
    ("edit", "named"),
    [
        (lambda d: d["algos"]["ppo"].update(warp=1), "algos.ppo.warp: unknown key"),
        (lambda d: d["algos"]["ppo"].update(clip=-0.2), "algos.ppo.clip: -0.2 is out of range (0.0, 1.0)"),
        (lambda d: d["envs"]["vista"].update(road_width="wide"), "envs.vista.road_width: 'wide' has the wrong type"),
    ],
)
def test_params_check_exits_2_naming_the_key(tmp_path: Path, edit, named: str) -> None:
    data = yaml.safe_load(paths.PARAMS.read_text())
    edit(data)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    result = run("params", "check", str(bad))
    assert result.returncode == 2
    assert named in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "Traceback" not in result.stderr
