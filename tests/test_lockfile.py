"""``avlib.lockfile.record`` writes what ``dvc commit --force`` writes, byte for byte, on a small DVC project."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from pipeline_fixtures import BIN, sh

from avlib.lockfile import RecordError, record

DVC_YAML = """stages:
  make:
    foreach: [a, b, c]
    do:
      cmd: python -c "print('${item}')"
      deps: [src.txt]
      params: [x]
      outs:
        - out/${item}:
            cache: false
            persist: true
  sum:
    cmd: cat out/a/v out/b/v > total
    deps: [out/a, out/b]
    outs: [total]
"""


@pytest.fixture
def project(tmp_path: Path) -> tuple[Path, dict[str, str]]:
    """A DVC project (no git) whose stages are all recorded, then two of them changed by hand."""
    root = tmp_path / "project"
    root.mkdir()
    env = {"PATH": f"{BIN}:/usr/bin:/bin", "HOME": str(tmp_path), "DVC_NO_ANALYTICS": "1"}
    (root / "dvc.yaml").write_text(DVC_YAML)
    (root / "params.yaml").write_text("x: 1\n")
    (root / "src.txt").write_text("source\n")
    for item in "abc":
        (root / "out" / item).mkdir(parents=True)
        (root / "out" / item / "v").write_text(f"{item}\n")
    (root / "total").write_text("a\nb\n")
    sh([str(BIN / "dvc"), "init", "--no-scm", "-q"], root, env)
    sh([str(BIN / "dvc"), "commit", "--force", "--quiet"], root, env)
    for item in "ab":
        (root / "out" / item / "v").write_text(f"{item} trained\n")
    (root / "params.yaml").write_text("x: 2\n")
    return root, env


def test_record_writes_what_dvc_commit_writes(project: tuple[Path, dict[str, str]], tmp_path: Path) -> None:
    root, env = project
    before = (root / "dvc.lock").read_text()
    by_cli = tmp_path / "by-cli"
    shutil.copytree(root, by_cli)
    sh([str(BIN / "dvc"), "commit", "--force", "--quiet", "make@a", "make@b"], by_cli, env)

    record(root, ["make@a", "make@b"])

    after = (root / "dvc.lock").read_text()
    assert after == (by_cli / "dvc.lock").read_text()
    assert after != before and "x: 2" in after
    changed = set(re.findall(r"^(\S+):\s*$", sh([str(BIN / "dvc"), "status"], root, env), flags=re.M))
    assert changed == {"make@c", "sum"}, changed  # c still has the old parameter; sum reads the new a and b


def test_record_names_what_it_cannot_record(project: tuple[Path, dict[str, str]]) -> None:
    root, _ = project
    before = (root / "dvc.lock").read_bytes()
    with pytest.raises(RecordError, match=r"no such stage in .*dvc.yaml: make@d"):
        record(root, ["make@a", "make@d"])
    shutil.rmtree(root / "out" / "b")
    with pytest.raises(RecordError, match=r"output 'out/b' does not exist"):
        record(root, ["make@b"])
    assert (root / "dvc.lock").read_bytes() == before  # nothing half-written
