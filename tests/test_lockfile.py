"""``avlib.lockfile.record`` writes what ``dvc commit --force`` writes, byte for byte, on a small DVC project."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from pipeline_fixtures import BIN, sh

from avlib.lockfile import DamagedLock, RecordError, record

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


def test_record_writes_what_dvc_commit_writes_for_values_yaml_readers_disagree_on(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """What this project's lock holds: a float without a dot (YAML 1.1 readers take 5e-05 for a string), a null, a
    nested parameter, a command longer than a line (DVC's dumper folds it) and text outside ASCII."""
    root = tmp_path / "values"
    root.mkdir()
    env = {"PATH": f"{BIN}:/usr/bin:/bin", "HOME": str(tmp_path), "DVC_NO_ANALYTICS": "1"}
    long_cmd = "python -c \"print('" + "a fairly long command line, " * 6 + "über')\" > made"
    (root / "dvc.yaml").write_text(f"stages:\n  kept:\n    cmd: cat src.txt\n    deps: [src.txt]\n    params: [lr]\n"
                                   f"  make:\n    cmd: >-\n      {long_cmd}\n"
                                   "    deps: [src.txt]\n    params: [lr, cap, env.reward, env.start_seed]\n"
                                   "    outs: [made]\n")
    (root / "params.yaml").write_text("lr: 5e-05\ncap: null\nenv: {reward: paper, start_seed: 47}\n")
    (root / "made").write_text("x\n")
    (root / "src.txt").write_text("source\n")
    sh([str(BIN / "dvc"), "init", "--no-scm", "-q"], root, env)
    sh([str(BIN / "dvc"), "commit", "--force", "--quiet"], root, env)
    (root / "params.yaml").write_text("lr: 1e-04\ncap:\nenv: {reward: über, start_seed: 48}\n")
    with (root / "dvc.yaml").open("a") as fh:  # a stage the lock has no entry for yet: it goes last
        fh.write("  added:\n    cmd: cat src.txt made\n    deps: [src.txt, made]\n")
    by_cli = tmp_path / "by-cli"
    shutil.copytree(root, by_cli)
    sh([str(BIN / "dvc"), "commit", "--force", "--quiet", "make", "added"], by_cli, env)

    monkeypatch.chdir(root)  # as avlib reproduce runs (DVC's run cache places a cached output's stage from the cwd)
    record(root, ["make", "added"])

    after = (root / "dvc.lock").read_text(encoding="utf-8")
    assert after == (by_cli / "dvc.lock").read_text(encoding="utf-8")
    assert "lr: 5e-05" in after and "lr: 0.0001" in after and "start_seed: 48" in after and "über" in after
    assert after.index("  kept:") < after.index("  make:") < after.index("  added:")


def test_record_names_what_it_cannot_record(project: tuple[Path, dict[str, str]]) -> None:
    root, _ = project
    before = (root / "dvc.lock").read_bytes()
    with pytest.raises(RecordError, match=r"no such stage in .*dvc.yaml: make@d"):
        record(root, ["make@a", "make@d"])
    shutil.rmtree(root / "out" / "b")
    with pytest.raises(RecordError, match=r"output 'out/b' does not exist"):
        record(root, ["make@b"])
    assert (root / "dvc.lock").read_bytes() == before  # nothing half-written


def test_record_replaces_the_lock_and_never_writes_into_it(project: tuple[Path, dict[str, str]]) -> None:
    """A kill at any moment of the write leaves the old lock or the new one: the new one is a file written beside
    it and renamed over it (a new inode), the old one is never opened for writing (its inode keeps its bytes)."""
    root, _ = project
    lock = root / "dvc.lock"
    before = lock.read_bytes()
    old = lock.open("rb")  # the old inode, as a reader that opened it before the write sees it
    try:
        record(root, ["make@a"])
        assert old.read() == before
    finally:
        old.close()
    assert lock.read_bytes() != before
    assert not [p.name for p in root.iterdir() if p.name.startswith(".dvc.lock.")]  # no temporary left


def test_record_on_a_full_disk_leaves_the_old_lock(project: tuple[Path, dict[str, str]]) -> None:
    """A disk that fills during the write (a file-size limit here, below the lock's size and above DVC's state
    database's): one line, the old lock intact."""
    root, env = project
    lock = root / "dvc.lock"
    padding = "".join(f"    - path: out/pad{i}\n      hash: md5\n      md5: a{i:031d}\n      size: 1\n" for i in range(3_000))
    lock.write_text(lock.read_text() + "  padding:\n    cmd: pad\n    outs:\n" + padding)  # the project's lock's size
    before = lock.read_bytes()
    script = ("import resource, signal, sys; from pathlib import Path; from avlib.lockfile import record, RecordError\n"
              "signal.signal(signal.SIGXFSZ, signal.SIG_IGN)\n"
              f"resource.setrlimit(resource.RLIMIT_FSIZE, ({len(before) // 2}, resource.RLIM_INFINITY))\n"
              "try:\n    record(Path('.'), ['make@a', 'make@b'])\n"
              "except RecordError as exc:\n    sys.exit(str(exc))\n")
    result = subprocess.run([sys.executable, "-c", script], cwd=root, capture_output=True, text=True,
                            env=dict(env, PYTHONPATH=str(Path(__file__).resolve().parents[1])))
    assert result.returncode == 1, result.stderr
    err = result.stderr.strip().splitlines()
    assert len(err) == 1 and "dvc.lock: cannot write (File too large)" in err[0], err[-3:]
    assert "is intact" in err[0]
    assert lock.read_bytes() == before
    assert not [p.name for p in root.iterdir() if p.name.startswith(".dvc.lock.")]


def test_record_into_a_read_only_lock_is_one_line(project: tuple[Path, dict[str, str]]) -> None:
    root, _ = project
    lock = root / "dvc.lock"
    before = lock.read_bytes()
    lock.chmod(0o444)
    try:
        with pytest.raises(RecordError, match=r"dvc.lock: is read-only; make it writable"):
            record(root, ["make@a"])
    finally:
        lock.chmod(0o644)
    assert lock.read_bytes() == before


@pytest.mark.parametrize("damage", ["empty", "cut", "garbage"])
def test_record_refuses_a_damaged_lock(project: tuple[Path, dict[str, str]], damage: str) -> None:
    root, _ = project
    lock = root / "dvc.lock"
    text = lock.read_text()
    broken = {"empty": "", "cut": text[: text.rindex("nfiles") + 2], "garbage": "stages: [1, 2\n"}[damage]
    lock.write_text(broken)
    with pytest.raises(DamagedLock, match=r"dvc.lock: .*`git checkout dvc.lock`, then run `avlib reproduce`"):
        record(root, ["make@a"])
    assert lock.read_text() == broken  # left for the user to restore, not overwritten by a lock of one stage
