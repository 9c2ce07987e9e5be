"""REINFORCE, A2C and PPO give the bytes they gave before the trainer became algorithm-agnostic (the references in
``tests/data/onpolicy_reference``, recorded with the earlier trainer; see the README there).

The references come from a CPU with AVX2 and no AVX-512. torch picks its kernels by instruction set, and its
AVX-512 ones round differently in the last bits, so the runs here hold its kernel libraries to AVX2 (ATen, oneDNN,
MKL; OpenBLAS as well). These settings are read when the libraries load, so the runs go in a subprocess.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from avlib.train.records import TIME_COLUMNS

REFERENCE = Path(__file__).parent / "data" / "onpolicy_reference"
NAMES = sorted(p.stem for p in REFERENCE.glob("*.csv"))
AVX2_KERNELS = {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2", "MKL_ENABLE_INSTRUCTIONS": "AVX2",
                "OPENBLAS_CORETYPE": "Haswell"}

RUNS = """
import sys
from pathlib import Path
import torch
from test_train import spec_for, tiny_params
from avlib.train import train
torch.set_num_threads(1)
out = Path(sys.argv[1])
for name in sys.argv[2:]:
    params = tiny_params()
    if name == "a2c-cnn-async":
        params.algos.a2c.vector = "async"
    if name == "ppo-cnn-episode-end-update":
        params.algos.ppo.episode_end = "update"
    algo, model = name.split("-")[:2]
    train(spec_for(algo, model, seed=3, episodes=3, params=params), out / name, device="cpu", progress=False)
"""


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Every reference configuration trained once with today's trainer, torch held to AVX2 kernels."""
    out = tmp_path_factory.mktemp("onpolicy")
    tests = str(Path(__file__).parent)
    env = {**os.environ, **AVX2_KERNELS, "PYTHONPATH": os.pathsep.join([tests, os.environ.get("PYTHONPATH", "")])}
    subprocess.run([sys.executable, "-c", RUNS, str(out), *NAMES], env=env, cwd=tests, check=True, timeout=900)
    return out


def _without_time(path: Path) -> str:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [i for i, c in enumerate(rows[0]) if c not in TIME_COLUMNS]
    return "".join(",".join(r[i] for i in keep) + "\n" for r in rows)


@pytest.mark.parametrize("name", NAMES)
def test_on_policy_runs_match_the_recorded_references(runs: Path, name: str) -> None:
    assert _without_time(runs / name / "episodes.csv") == (REFERENCE / f"{name}.csv").read_text()
