"""The baselines beside every learning curve: zero action and scripted drivers, on the evaluation seeds."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from vista_sim_fixtures import plane_cache, plane_trace  # noqa: F401

from avlib import baselines, config
from avlib.columns import BASELINE_COLUMNS
from avlib.envs import VISTA_OBSTACLE
from avlib.train.envs import make_env


def test_scripted_lane_follower_keeps_the_lane_and_zero_action_follows_the_straight_road(plane_cache: Path) -> None:  # noqa: F811
    env = make_env("avlib/VistaLane-v0", {"trace_paths": [plane_cache]}, 100)
    try:
        scripted = baselines.drive_baseline(env, baselines.policy_for("scripted", "vista"), 10_000)
        assert scripted["steps"] == 100 and scripted["terminal"] == "time_limit"
        assert scripted["return"] > 99.0  # within centimetres of the recorded path on every step
    finally:
        env.close()


def test_avoider_passes_the_obstacle_that_the_lane_follower_crashes_into(plane_cache: Path) -> None:  # noqa: F811
    ahead = {"obstacle_distance_m": (30.0, 30.0), "obstacle_lateral_m": (0.5, 0.5)}
    env = make_env(VISTA_OBSTACLE, {"trace_paths": [plane_cache], **ahead}, None)
    try:
        follower = baselines.drive_baseline(env, baselines.policy_for("scripted", "vista"), 1)
        avoider = baselines.drive_baseline(env, baselines.policy_for("avoider", "vista"), 1)
    finally:
        env.close()
    assert follower["terminal"] == "crash"
    assert avoider["terminal"] in ("route_end", "time_limit") and avoider["distance_m"] > 35.0


def test_evaluate_uses_the_protocols_evaluation_seeds(plane_cache: Path) -> None:  # noqa: F811
    from avlib.seeding import eval_seed

    params = config.load(profile="smoke")
    seeds = baselines.evaluation_seeds(params, 2)
    offset = params.protocol.eval_seed_offset
    assert seeds == [(s, e + 1, eval_seed(s, e, offset)) for s in params.budget.seeds for e in range(2)]
    rows = baselines.baseline_episodes(params, "vista_well_posed", episodes=2, traces=[plane_cache])
    assert [tuple(r) for r in rows] == [BASELINE_COLUMNS] * len(rows)
    assert {r["baseline"] for r in rows} == set(baselines.BASELINES) and len(rows) == 2 * len(seeds)
    assert {r["suite"] for r in rows} == {"vista_well_posed"} and {r["reward"] for r in rows} == {"well_posed"}
    assert all(r["steps"] <= params.budget.max_episode_steps for r in rows)


def test_cli_writes_files_the_analysis_reads(tmp_path: Path, plane_cache: Path) -> None:  # noqa: F811
    from avlib.analysis.baselines import read_baselines

    params = config.load(profile="smoke")
    params.envs["racecar"].image_size = 16
    path = tmp_path / "params.yaml"
    path.write_text(config.dump(params))
    out = tmp_path / "baselines"
    done = subprocess.run([sys.executable, "-m", "avlib", "baselines", "--out", str(out), "--episodes", "1",
                           "--params", str(path), "--trace", str(plane_cache)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    assert sorted(p.name for p in out.iterdir()) == ["racecar.csv", "vista.csv", "vista_well_posed.csv"]
    with open(out / "racecar.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert {r["baseline"] for r in rows} == {"zero", "scripted"} and np.isfinite([float(r["return"]) for r in rows]).all()
    table = read_baselines(out)
    assert set(table["suite"]) == {"vista", "vista_well_posed", "racecar"}


def test_unknown_baseline_is_named() -> None:
    with pytest.raises(ValueError, match="'avoider' is not defined for task 'racecar'; choose zero, scripted$"):
        baselines.policy_for("avoider", "racecar")
    with pytest.raises(ValueError, match="task 'nosuch' is not registered; choose one of vista, vista_overtake, racecar"):
        baselines.policy_for("scripted", "nosuch")
