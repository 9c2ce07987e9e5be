"""REINFORCE, A2C and PPO give the bytes they gave before the trainer became algorithm-agnostic (the references in
``tests/data/onpolicy_reference``, recorded with the earlier trainer; see the README there)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
import torch
from test_train import spec_for, tiny_params

from avlib.train import train
from avlib.train.records import TIME_COLUMNS

REFERENCE = Path(__file__).parent / "data" / "onpolicy_reference"


def _params(name: str):
    params = tiny_params()
    if name == "a2c-cnn-async":
        params.algos.a2c.vector = "async"
    if name == "ppo-cnn-episode-end-update":
        params.algos.ppo.episode_end = "update"
    return params


def _without_time(path: Path) -> str:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    keep = [i for i, c in enumerate(rows[0]) if c not in TIME_COLUMNS]
    return "".join(",".join(r[i] for i in keep) + "\n" for r in rows)


@pytest.mark.parametrize("name", sorted(p.stem for p in REFERENCE.glob("*.csv")))
def test_on_policy_runs_match_the_recorded_references(tmp_path: Path, name: str) -> None:
    torch.set_num_threads(1)
    algo, model = name.split("-")[:2]
    csv_path = train(spec_for(algo, model, seed=3, episodes=3, params=_params(name)), tmp_path / "run", device="cpu",
                     progress=False)
    assert _without_time(csv_path) == (REFERENCE / f"{name}.csv").read_text()
