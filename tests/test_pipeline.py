"""The real pipeline at smoke scale: real DVC, real papermill, real environments and training.

A temporary copy of the repository (its tracked and untracked-but-not-ignored files) becomes a fresh git
repository; ``dvc repro`` runs every stage with ``profile: smoke``. The test then checks that Table 1 and the
three figures exist and agree with the run CSVs, that a second ``dvc repro`` has nothing to do, and that
changing one algorithm's parameter invalidates only the stages that read it.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from avlib import paths

pytestmark = [pytest.mark.slow, pytest.mark.timeout(3600)]

BIN = Path(sys.executable).parent


def _sh(cmd: list[str], cwd: Path, env: dict[str, str], timeout: int = 1800) -> str:
    result = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, f"{' '.join(cmd)} failed:\n{result.stdout[-4000:]}\n{result.stderr[-4000:]}"
    return result.stdout


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    root = tmp_path_factory.mktemp("compendium")
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=paths.ROOT, capture_output=True,
                           check=True).stdout.decode().split("\0")
    for name in filter(None, files):
        src = paths.ROOT / name
        if src.is_file():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, root / name)
    params = root / "params.yaml"
    params.write_text(re.sub(r"(?m)^profile: \w+", "profile: smoke", params.read_text()))
    env = dict(os.environ, AVLIB_ROOT=str(root), PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}", PYTHONHASHSEED="0")
    for cmd in (["git", "init", "-q"], ["git", "add", "-A"],
                ["git", "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "copy"]):
        _sh(cmd, root, env)
    _sh([str(BIN / "dvc"), "repro"], root, env, timeout=3000)
    return root, env


def _trial_mean(root: Path, suite: str, config: str) -> pd.Series:
    frames = [pd.read_csv(csv) for csv in sorted((root / "data/runs" / suite / config).glob("trial*/episodes.csv"))]
    assert len(frames) == 2, f"smoke runs 2 trials of {config}"
    return pd.concat(frames).groupby("episode")["eval_return"].mean()


def test_table1_matches_the_run_csvs(repo: tuple[Path, dict[str, str]]) -> None:
    root, _ = repo
    table = pd.read_csv(root / "data/analysis/tables/table1.csv")
    configs = {suite: set(rows["config"]) for suite, rows in table.groupby("suite")}
    assert configs == {"vista": {"reinforce-cnn", "a2c-cnn", "ppo-cnn", "a2c-vit", "ppo-vit"}, "racecar": {"a2c-resnet50"}}
    for row in table.itertuples():
        curve = _trial_mean(root, row.suite, row.config)
        if np.ptp(curve.to_numpy()) == 0:
            assert np.isnan(row.pearson_r)
            continue
        r, p = stats.pearsonr(curve.index.to_numpy(), curve.to_numpy())
        assert row.pearson_r == pytest.approx(r, abs=1e-9) and row.p_value == pytest.approx(p, rel=1e-6)
    assert (root / "paper/tables/table1.md").read_text().count("|") > 10


def test_figures_videos_and_readme_exist(repo: tuple[Path, dict[str, str]]) -> None:
    root, _ = repo
    for name in ("figure1_left", "figure2", "figure3"):
        for ext in ("png", "pdf"):
            path = root / "paper/figures" / f"{name}.{ext}"
            assert path.stat().st_size > 1000, path
    videos = {p.stem for p in (root / "paper/videos").glob("*.mp4")}
    assert videos == {"vista-reinforce-cnn", "vista-a2c-cnn", "vista-ppo-cnn", "vista-a2c-vit", "vista-ppo-vit",
                      "racecar-a2c-resnet50"}, videos
    readme = (root / "paper/README.md").read_text()
    assert "figure2" in readme and "Table 1" in readme
    metrics = json.loads((root / "data/analysis/metrics.json").read_text())
    assert metrics


def _stages_changed_by(root: Path, env: dict[str, str], old: str, new: str) -> set[str]:
    """The stages ``dvc status`` reports after replacing ``old`` by ``new`` in params.yaml (restored afterwards)."""
    params = root / "params.yaml"
    original = params.read_text()
    assert old in original
    params.write_text(original.replace(old, new))
    try:
        status = _sh([str(BIN / "dvc"), "status"], root, env)
    finally:
        params.write_text(original)
    return set(re.findall(r"^(\S+):\s*$", status, flags=re.M))


def test_second_repro_does_nothing_and_a_parameter_reruns_only_its_readers(repo: tuple[Path, dict[str, str]]) -> None:
    root, env = repo
    status = _sh([str(BIN / "dvc"), "status"], root, env)
    assert "up to date" in status, status
    changed = _stages_changed_by(root, env, "  reinforce:\n    gamma: 0.95", "  reinforce:\n    gamma: 0.9")
    assert changed == {f"train_vista@exp0-{k}" for k in range(4)}
    # A setting every network reads (the compute precision) invalidates every training stage, and nothing upstream.
    changed = _stages_changed_by(root, env, "  precision: fp32", "  precision: bf16")
    training = {f"train_vista@exp{i}-{k}" for i in range(5) for k in range(4)} | {f"train_racecar@exp0-{k}" for k in range(4)}
    assert changed == training
