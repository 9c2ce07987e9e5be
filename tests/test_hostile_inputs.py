"""Hostile inputs of issue 32, each at small scale: one clear line and nothing lost, never a traceback.

Each case was once a traceback, lost data or a silently wrong result; these tests keep it fixed.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from pipeline_fixtures import BIN, sh

from avlib import cli, paths

REPO = Path(__file__).resolve().parents[1]


def one_line_error(argv: list[str], capsys: pytest.CaptureFixture) -> str:
    """Run the CLI in-process; assert exit 2 with exactly one short stderr line and return it."""
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and len(err[0]) < 400, err[0]
    return err[0]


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
    monkeypatch.setattr(paths, "ROOT", root)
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
