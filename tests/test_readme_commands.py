"""Every command the README gives a user resolves as written.

The pipeline test runs the README's commands that do real work (``make reproduce PROFILE=smoke``, ``make paper``)
in a fresh clone. Here, cheaply, every other command is checked against what it names: a ``make`` target's dry
run must succeed and every program its recipe calls must be on the ``PATH`` ``make`` sets up (the venv's
``bin``), an ``avlib`` command must parse with avlib's own argument parser, a DVC stage it names must exist,
and a script must be valid bash. So the README cannot drift from the Makefile, the command line or ``dvc.yaml``.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from avlib import paths
from avlib.cli import COMMANDS, build_parser

BIN = Path(sys.executable).parent
README = (paths.ROOT / "README.md").read_text()
SHELL_WORDS = {"cd", "mkdir", "rm", "test", "touch", "echo", "grep", "true", "@test"}
"""Shell built-ins and coreutils a recipe may use (found on any machine)."""


def _commands() -> list[str]:
    """Commands in the README: lines of ```bash blocks and inline code spans that start with a program."""
    found = []
    for block in re.findall(r"```bash\n(.*?)```", README, flags=re.S):
        found += [line.split("#", 1)[0].strip() for line in block.splitlines() if line.strip()]
    found += re.findall(r"`((?:make|avlib|\.venv/bin/dvc|dvc|bash) [^`]+|make)`", README)
    return sorted({c for c in found if c})


COMMANDS_IN_README = _commands()


def test_the_readme_gives_the_main_commands() -> None:
    for expected in ("make reproduce", "make test", "make paper", "make reproduce PROFILE=quick"):
        assert expected in COMMANDS_IN_README, expected


def _make_dry_run(args: list[str]) -> list[str]:
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}")
    result = subprocess.run(["make", "-n", "--no-print-directory", *args], cwd=paths.ROOT, env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    return [line for line in result.stdout.splitlines() if line.strip()]


@pytest.mark.parametrize("command", [c for c in COMMANDS_IN_README if c.split()[0] == "make"])
def test_a_make_command_runs_programs_that_exist(command: str) -> None:
    # `make -n` prints the recipes it would run (the venv's stamp is current here, so mostly the target's own).
    made: list[str] = []  # virtual environments the recipe creates before it runs their programs
    for line in _make_dry_run(shlex.split(command)[1:]):
        words = shlex.split(line)
        program = words[0]
        made += [os.path.join(paths.ROOT, words[i + 2], "") for i in range(len(words) - 2) if words[i:i + 2] == ["-m", "venv"]]
        in_made = os.path.join(paths.ROOT, program).startswith(tuple(made)) if made else False
        if program in SHELL_WORDS or program.startswith(("$", "(")) or in_made:
            continue
        found = shutil.which(program, path=f"{BIN}{os.pathsep}{os.environ['PATH']}")
        assert found or (paths.ROOT / program).exists(), f"{command}: its recipe runs {program!r}, which is not installed"


@pytest.mark.parametrize("command", [c for c in COMMANDS_IN_README if c.split()[0] == "avlib"])
def test_an_avlib_command_parses(command: str) -> None:
    words = shlex.split(command)[1:]
    assert words[0] in COMMANDS, f"{command}: avlib has no command {words[0]!r}"
    if words[1:] and not any(w.isupper() or w == "..." for w in shlex.split(command)):  # a full command, not a synopsis
        build_parser().parse_args(words)


@pytest.mark.parametrize("command", [c for c in COMMANDS_IN_README if "dvc" in c.split()[0]])
def test_a_dvc_command_names_real_stages(command: str) -> None:
    from dvc.repo import Repo

    with Repo(str(paths.ROOT)) as repo:
        stages = {s.addressing for s in repo.index.stages} | {s.name for s in repo.index.stages}
    words = shlex.split(command)
    assert words[1] in ("repro", "commit", "metrics", "plots", "status", "dag"), command
    for word in words[2:]:
        if not word.startswith("-") and words[1] in ("repro", "commit"):
            assert word in stages, f"{command}: dvc.yaml has no stage {word!r}"


@pytest.mark.parametrize("command", [c for c in COMMANDS_IN_README if c.split()[0] == "bash"])
def test_a_script_the_readme_runs_is_valid_bash(command: str) -> None:
    script = paths.ROOT / shlex.split(command)[1]
    assert script.is_file(), command
    assert subprocess.run(["bash", "-n", str(script)], capture_output=True).returncode == 0


def test_the_command_line_synopsis_lists_only_real_commands() -> None:
    synopsis = re.search(r"## The command line\n\n```text\n(.*?)```", README, flags=re.S)
    assert synopsis
    names = {line.split()[1] for line in synopsis.group(1).splitlines() if line.startswith("avlib ")}
    assert names == set(COMMANDS), names ^ set(COMMANDS)


def test_make_lab_allows_root_only_for_root_and_keeps_jupyters_localhost_and_token() -> None:
    (line,) = [line for line in _make_dry_run(["-o", ".venv/.avlib-installed", "lab"]) if "jupyter lab" in line]
    assert ("--allow-root" in line) is (os.geteuid() == 0), line
    assert not any(opt in line for opt in ("--ip", "--IdentityProvider.token", "--ServerApp.token", "--no-browser")), line


def test_the_python_example_runs_on_a_fresh_clone(tmp_path: Path) -> None:
    """The README's Python example, where the traces are not recorded yet (a fresh clone: ``params.yaml`` and an
    empty ``data/``), runs and gives the observation it describes."""
    (code,) = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    shutil.copy2(paths.PARAMS, tmp_path / "params.yaml")
    (tmp_path / "data").mkdir()
    check = code + "\nassert obs.shape == (70, 310, 3) and str(obs.dtype) == 'uint8', obs.shape\n"
    result = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, capture_output=True, text=True, timeout=300,
                            env=dict(os.environ, AVLIB_ROOT=str(tmp_path)))
    assert result.returncode == 0, result.stderr[-3000:]
