"""The authors' readings of the VISTA task, checked against their definitions (not against avlib's own code).

Reward: ``lane - 10 |Buffer(P_ego, 5) ∩ P_other| / |Buffer(P_ego, 5)|``, floored at 0, computed here with shapely
from the poses; fixed starts; the bounded Gaussian head; the heading bound of VISTA's terminal condition; no step cap.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from vista_sim_fixtures import plane_cache, plane_trace  # noqa: F401

from avlib.envs import VISTA_LANE, VISTA_OBSTACLE

BESIDE = {"obstacle_distance_m": (20.0, 20.0), "obstacle_lateral_m": (3.0, 3.0)}
"""An obstacle 20 m ahead, 3 m to the side (the edge of the authors' lateral range): driving straight passes it."""
TRACE_SPEED, DT = 12.0, 1.0 / 30.0
"""The plane trace's speed (m/s) and the simulator's step (s)."""


@pytest.fixture
def trace(plane_cache: Path) -> Path:  # noqa: F811
    return plane_cache


def authors_reward(ego: tuple[float, float, float], other: np.ndarray, lateral: float, floor: float | None) -> float:
    """The authors' step reward from the definition: boxes built with shapely, the ego's buffered by 5 m."""
    from shapely import affinity
    from shapely.geometry import Polygon, box

    car = affinity.translate(affinity.rotate(box(-2.5, -1.0, 2.5, 1.0), ego[2], use_radians=True), ego[0], ego[1])
    grown = car.buffer(5.0)
    reward = 1.0 - (abs(lateral) / 2.0) ** 2 - 10.0 * grown.intersection(Polygon(other)).area / grown.area
    return reward if floor is None else max(reward, floor)


def drive_past(trace: Path, steps: int = 150, **task) -> tuple[list[float], list[float], dict]:
    """Drive the recorded path (zero curvature) past the obstacle: the env's rewards and the definition's."""
    env = gym.make(VISTA_OBSTACLE, trace_paths=[trace], **BESIDE, **task)
    env.reset(seed=0, options={"start_index": 0})
    obstacle = env.unwrapped._obstacle.footprint
    floor = task.get("reward_floor")
    got, expected = [], []
    for _ in range(steps):
        _, reward, term, trunc, info = env.step(np.zeros(1, np.float32))
        if term or trunc:
            break
        got.append(reward)
        expected.append(authors_reward(env.unwrapped.driver_state().ego, obstacle, info["lateral_m"], floor))
    assert info["obstacle_distance_m"] < -10.0, "the drive must get past the obstacle"
    return got, expected, info


def test_the_buffered_denominator_is_the_authors_reward_and_a_pass_costs_tens_not_hundreds(trace: Path) -> None:
    got, expected, _ = drive_past(trace, collision_denominator="buffered")
    assert got == pytest.approx(expected, abs=1e-4)
    cost = sum(1.0 - r for r in got)
    assert 3.0 < cost < 100.0, cost  # tens of points over the whole pass
    today, _, _ = drive_past(trace)  # the car's own area: ~16x as much
    assert sum(1.0 - r for r in today) > 200.0


def test_with_the_floor_no_step_is_negative(trace: Path) -> None:
    got, expected, _ = drive_past(trace, collision_denominator="buffered", reward_floor=0.0)
    assert got == pytest.approx(expected, abs=1e-4) and min(got) >= 0.0
    unfloored, _, _ = drive_past(trace)  # the car's own area: steps far below 0 ...
    floored, expected, _ = drive_past(trace, reward_floor=0.0)  # ... raised to the floor, one by one
    assert min(unfloored) < -1.0 and floored == pytest.approx([max(r, 0.0) for r in unfloored], abs=1e-9)
    assert min(floored) == 0.0


def test_a_crash_step_pays_zero_under_the_authors_readings(trace: Path) -> None:
    env = gym.make(VISTA_OBSTACLE, trace_paths=[trace], obstacle_distance_m=(20.0, 20.0), obstacle_lateral_m=(0.0, 0.0),
                   collision_denominator="buffered", reward_floor=0.0)
    env.reset(seed=0, options={"start_index": 0})
    for _ in range(200):
        _, reward, term, _, info = env.step(np.zeros(1, np.float32))
        if term:
            break
    assert info["terminal"] == "crash" and reward == 0.0


def test_a_fixed_start_repeats_the_first_view_while_the_obstacle_moves(trace: Path) -> None:
    lane = gym.make(VISTA_LANE, trace_paths=[trace], start_seed=47)
    first = [lane.reset(seed=seed) for seed in range(4)]
    assert all(np.array_equal(first[0][0], obs) for obs, _ in first)
    assert len({info["frame"] for _, info in first}) == 1
    drawn = gym.make(VISTA_LANE, trace_paths=[trace])
    assert len({drawn.reset(seed=seed)[1]["frame"] for seed in range(4)}) > 1  # today: a start per episode

    env = gym.make(VISTA_OBSTACLE, trace_paths=[trace], start_seed=47)
    starts, places = set(), set()
    for seed in (0, 1, 2, 10_000, 10_001):  # training and evaluation seeds alike
        _, info = env.reset(seed=seed)
        state = env.unwrapped.driver_state()
        starts.add((info["trace"], info["frame"], tuple(np.round(state.ego, 9))))
        places.add((round(info["obstacle_distance_m"], 6), round(state.obstacle[1], 6)))
    assert len(starts) == 1 and len(places) == 5


def _authors_policy(algo: str | None = None, bias: float | None = None):
    from avlib.models import ModelsConfig, create_policy

    obs = gym.spaces.Box(0, 255, (70, 310, 3), np.uint8)
    act = gym.spaces.Box(-0.3351, 0.3351, (1,), np.float32)  # VISTA's controller box, 1/m
    torch.manual_seed(0)
    policy = create_policy("cnn", obs, act, ModelsConfig(head="authors"), algo=algo).eval()
    if bias is not None:  # drive both raw outputs to an extreme
        with torch.no_grad():
            policy.actor[-1].weight.zero_()
            policy.actor[-1].bias.fill_(bias)
    return policy, act


def _in_curvature(policy, act) -> tuple[np.ndarray, np.ndarray]:
    """``(mu, sigma)`` in 1/m, as the environment receives them (``ActionScaler`` maps [-1, 1] onto the box)."""
    from avlib.train.envs import ActionScaler

    x = torch.randint(0, 256, (8, 70, 310, 3), dtype=torch.uint8, generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        mu, sigma, _ = policy(x)
    scaler = ActionScaler(act)
    return scaler(mu.numpy()).astype(np.float64), (scaler(sigma.numpy()) - scaler(np.zeros_like(sigma.numpy())))


def test_the_authors_head_starts_near_sigma_0055_and_keeps_its_bounds() -> None:
    mu, sigma = _in_curvature(*_authors_policy())
    assert np.all(np.abs(mu) <= 0.125) and sigma == pytest.approx(np.full_like(sigma, 0.055), abs=2e-3)
    for extreme, mu_end, sigma_end in ((1e3, 0.125, 0.105), (-1e3, -0.125, 0.005)):
        mu, sigma = _in_curvature(*_authors_policy(bias=extreme))
        assert mu == pytest.approx(np.full_like(mu, mu_end), abs=1e-5)
        assert sigma == pytest.approx(np.full_like(sigma, sigma_end), abs=1e-5)
    _, sigma = _in_curvature(*_authors_policy(algo="reinforce"))
    assert sigma == pytest.approx(np.full_like(sigma, 0.010), abs=5e-4)  # REINFORCE: 0.01 sigmoid + 0.005
    _, sigma = _in_curvature(*_authors_policy(algo="reinforce", bias=1e3))
    assert sigma == pytest.approx(np.full_like(sigma, 0.015), abs=1e-5)


def test_the_default_head_is_todays() -> None:
    from avlib.models import ModelsConfig, create_policy

    obs = gym.spaces.Box(0, 255, (70, 310, 3), np.uint8)
    act = gym.spaces.Box(-0.3351, 0.3351, (1,), np.float32)
    torch.manual_seed(0)
    policy = create_policy("cnn", obs, act, ModelsConfig()).eval()
    _, sigma = _in_curvature(policy, act)
    assert sigma == pytest.approx(np.full_like(sigma, 0.03 * 0.3351), rel=0.05)  # init_sigma of the half-range
    with pytest.raises(ValueError, match="head: authors needs a bounded action Box"):
        create_policy("cnn", obs, gym.spaces.Box(-np.inf, np.inf, (1,), np.float32), ModelsConfig(head="authors"))


def test_yaw_beyond_pi_over_10_ends_the_episode(trace: Path) -> None:
    """On the straight plane trace the relative yaw after n steps at curvature k is k * v * dt * n; VISTA's default
    terminal condition ends the episode at the first step beyond pi/10."""
    kappa = 0.05  # below the steering-wheel limit (0.0560 1/m): only the heading bound can end it
    first_beyond = math.floor(math.pi / 10 / (kappa * TRACE_SPEED * DT)) + 1
    for name, rotation_limit in (("heading", "heading"), ("steering wheel", "steering_wheel")):
        env = gym.make(VISTA_LANE, trace_paths=[trace], rotation_limit=rotation_limit)
        env.reset(seed=0, options={"start_index": 0})
        yaws = []
        for _ in range(60):
            _, _, term, _, info = env.step(np.array([kappa], np.float32))
            yaws.append(abs(info["yaw_rad"]))
            if term:
                break
        if name == "heading":
            assert info["terminal"] == "max_rotation" and len(yaws) == first_beyond
            assert yaws[-1] > math.pi / 10 >= yaws[-2]
        else:
            assert info["terminal"] == "out_of_lane" and len(yaws) > first_beyond  # the wheel stays inside 130 deg


def test_the_heading_bound_is_relative_to_the_road_not_absolute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """On a road turning at 0.5 rad/s, following it turns the car past pi/10 in 0.63 s; the yaw relative to the
    recorded pose stays near 0, so VISTA's bound never ends the episode."""
    from vista_fixtures import write_tiny_trace

    from avlib import paths

    monkeypatch.setattr(paths, "DATA", tmp_path / "data")
    curve = write_tiny_trace(tmp_path / "curve", n=240, speed=10.0, yaw_rate=0.5)
    env = gym.make(VISTA_LANE, trace_paths=[curve], rotation_limit="heading", min_steps_ahead=100)
    env.reset(seed=0, options={"start_index": 0})
    heading0 = env.unwrapped.driver_state().ego[2]
    for t in range(1, 400):  # noqa: B007 - t is the episode length after the loop
        _, _, term, _, info = env.step(np.array([0.5 / 10.0], np.float32))  # the road's curvature
        if term:
            break
    turned = abs(env.unwrapped.driver_state().ego[2] - heading0)
    assert info["terminal"] == "route_end" and turned > 3 * math.pi / 10, (info["terminal"], turned)


def test_a_crash_is_more_than_5_percent_of_the_unbuffered_car_overlapped(trace: Path) -> None:
    from shapely import affinity
    from shapely.geometry import Polygon, box

    env = gym.make(VISTA_OBSTACLE, trace_paths=[trace], obstacle_distance_m=(20.0, 20.0),
                   obstacle_lateral_m=(1.5, 1.5))  # a 0.5 m wide strip of the two cars meets: ~2 % a step
    env.reset(seed=0, options={"start_index": 0})
    other = Polygon(env.unwrapped._obstacle.footprint)
    fractions = []
    for _ in range(200):
        _, _, term, _, info = env.step(np.zeros(1, np.float32))
        x, y, h = env.unwrapped.driver_state().ego
        car = affinity.translate(affinity.rotate(box(-2.5, -1.0, 2.5, 1.0), h, use_radians=True), x, y)
        fractions.append(car.intersection(other).area / car.area)
        if term:
            break
    assert info["terminal"] == "crash" and fractions[-1] > 0.05 >= max(fractions[:-1])
    assert sum(f > 0 for f in fractions[:-1]) >= 1  # it touched before the threshold


def _time_limits(env: gym.Env) -> list[int]:
    limits = []
    while isinstance(env, gym.Wrapper):
        if isinstance(env, gym.wrappers.TimeLimit):
            limits.append(env._max_episode_steps)
        env = env.env
    return limits


def test_no_step_cap_when_the_task_has_none(trace: Path) -> None:
    from avlib import config
    from avlib.train.envs import make_env, max_episode_steps

    uncapped = make_env(VISTA_LANE, {"trace_paths": [str(trace)], "max_episode_steps": None}, None)
    assert _time_limits(uncapped) == [] and uncapped.unwrapped._time_limit is None
    capped = make_env(VISTA_LANE, {"trace_paths": [str(trace)], "max_episode_steps": 50}, None)
    assert _time_limits(capped) == [50]
    assert _time_limits(make_env(VISTA_LANE, {"trace_paths": [str(trace)]}, None)) == [1000]  # registered
    for env, steps_before_end in ((capped, 50), (uncapped, None)):
        env.reset(seed=0, options={"start_index": 0})
        for t in range(1, 1000):  # noqa: B007 - t is the episode length after the loop
            _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
            if term or trunc:
                break
        if steps_before_end is None:
            assert term and not trunc and info["terminal"] == "route_end" and t > 200
        else:
            assert trunc and t == steps_before_end

    params = config.load()
    params.envs["vista"].max_episode_steps = None
    params.budget.max_episode_steps = None
    assert max_episode_steps("vista", params) is None
    params.budget.max_episode_steps = 60  # a profile's cap still applies
    assert max_episode_steps("vista", params) == 60


def test_a_run_records_its_head_so_a_checkpoint_rebuilds_it() -> None:
    from avlib import config
    from avlib.train import run_spec
    from avlib.train.spec import RunSpec

    params = config.load()
    params.models.head = "authors"
    params.models.authors_head.sigma_scale = 0.2
    spec = RunSpec.from_data(run_spec(params, VISTA_OBSTACLE, "ppo", "cnn", 0, episodes=1, traces=["t"]).to_data())
    assert spec.models.head == "authors" and spec.models.authors_head.sigma_scale == 0.2


def test_the_readings_bench_drives_the_authors_environment(trace: Path, tmp_path: Path,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    import argparse

    from avlib.bench import readings

    every = readings._policies
    kept = ("zero", "avoider", "untrained, authors' head (sigma 0.055")  # the CNN's forward passes are the cost
    monkeypatch.setattr(readings, "_policies", lambda *a: [p for p in every(*a) if p[0].startswith(kept)])
    settings = readings.selected_settings(["authors"])
    assert list(settings.values()) == [None]  # the env overrides of params.yaml: suites.vista
    rows, episodes = readings.measure([str(trace)], 1, [], settings)
    policies = {r["policy"] for r in rows}
    assert {"zero", "avoider"} < policies and any("authors' head" in p for p in policies)
    assert len(episodes) == len(policies) and all(e["terminal"] != "time_limit" for e in episodes)
    assert all(e["return"] >= 0.0 for e in episodes)  # floored steps, terminal step 0
    args = argparse.Namespace(trace=[str(trace)], episodes=1, sigmas=[0.03], setting=["nothing like it"],
                              name="x", out=tmp_path)
    assert readings.run(args) == 2 and not list(tmp_path.iterdir())
    args.setting, args.name = ["authors"], "../escape"
    assert readings.run(args) == 2 and not list(tmp_path.iterdir())
