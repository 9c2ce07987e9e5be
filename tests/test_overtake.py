"""The overtaking task (beyond the paper) on a real recording: API, the lead car's motion and drawing, the scripted
overtaker against the zero action, the reward's terms, determinism and bad settings."""

from __future__ import annotations

import hashlib
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from vista_fixtures import record_tiny_trace

from avlib.baselines import drive_baseline, policy_for
from avlib.envs import VISTA_LANE, VISTA_OVERTAKE, register_envs
from avlib.schema import ParamsError

register_envs()


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """24 s recorded on winding road 1 at 100x160 (the overtaking task needs 20 s of road ahead of a start)."""
    from avlib import paths

    root = tmp_path_factory.mktemp("overtake")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(paths, "DATA", root / "data")
        yield record_tiny_trace(root / "road1", road=1, seconds=24.0)


@pytest.fixture(autouse=True)
def _cache(trace: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from avlib import paths

    monkeypatch.setattr(paths, "DATA", trace.parent / "data")


def make(trace: Path, env_id: str = VISTA_OVERTAKE, **kwargs) -> gym.Env:
    return gym.make(env_id, trace_paths=[trace], **kwargs)


@pytest.mark.parametrize("obs", ["cnn", "vit"])
def test_check_env(trace, obs):
    from gymnasium.utils.env_checker import check_env

    env = make(trace, obs=obs, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    assert env.observation_space.shape == ((70, 310, 3) if obs == "cnn" else (144, 144, 3))
    _, info = env.reset(seed=0)
    assert info["lane_index"] == 0 and info["passed"] is False and 15.0 <= info["lead_gap_m"] <= 25.0


def test_scripted_overtaker_passes_and_the_zero_action_never_does(trace):
    env = make(trace, synthesis="vista")
    outcomes = {}
    for name in ("scripted", "zero"):  # the scripted driver of the overtaking task is the overtaker
        policy = policy_for(name, "vista_overtake")
        outcomes[name] = [drive_baseline(env, policy, seed)["terminal"] for seed in range(50)]
    passed = outcomes["scripted"].count("passed")
    assert passed >= 45 and "crash" not in outcomes["scripted"], outcomes["scripted"]
    assert "passed" not in outcomes["zero"]


def test_lead_car_drives_slower_than_the_trace_and_the_gap_closes(trace):
    env = make(trace, lead_speed_noise=0.0)
    _, info = env.reset(seed=3)
    gap = info["lead_gap_m"]
    for _ in range(20):
        _, _, terminated, _, info = env.step(np.zeros(1, np.float32))
        assert not terminated
        fraction = info["lead_speed_mps"] / info["speed_mps"]
        assert 0.39 < fraction < 0.71
        closing = gap - info["lead_gap_m"]
        assert closing == pytest.approx((info["speed_mps"] - info["lead_speed_mps"]) / 30.0, rel=0.1)
        gap = info["lead_gap_m"]


def _car_pixels(overtake: gym.Env, lane: gym.Env, seed: int, steps: int, obs: str) -> list[int]:
    """Pixels where the overtaking env's view differs from the same drive without the lead car."""
    first, _ = overtake.reset(seed=seed)
    start = overtake.unwrapped._start
    plain, _ = lane.reset(seed=seed, options={"start_index": start})
    counts = [int((first != plain).any(-1).sum())]
    for _ in range(steps):
        a, *_ = overtake.step(np.zeros(1, np.float32))
        b, *_ = lane.step(np.zeros(1, np.float32))
        counts.append(int((a != b).any(-1).sum()))
    return counts


@pytest.mark.parametrize("obs", ["cnn", "vit"])
def test_the_lead_car_is_drawn_at_its_moving_pose(trace, obs):
    overtake, lane = make(trace, obs=obs), make(trace, VISTA_LANE, obs=obs, min_steps_ahead=600)
    counts = _car_pixels(overtake, lane, seed=5, steps=30, obs=obs)
    assert counts[0] > 20  # the car is in view at the start
    assert counts[-1] > 1.5 * counts[0]  # and looms larger as the ego closes in


def test_terminal_rewards_and_the_step_reward_bound(trace):
    env = make(trace)
    rewards = {}
    for name, seed in (("scripted", 0), ("lane_follower", 0)):  # the lane follower ignores the lead car: a crash
        policy = policy_for(name, "vista_overtake")
        env.reset(seed=seed)
        policy.reset(env)
        steps = []
        while True:
            _, reward, terminated, truncated, info = env.step(policy(env))
            steps.append(reward)
            if terminated or truncated:
                break
        rewards[info["terminal"]] = steps
    assert set(rewards) == {"passed", "crash"}
    assert rewards["passed"][-1] == 100.0 and rewards["crash"][-1] == -100.0
    for steps in rewards.values():
        assert all(-1e-9 <= r <= 1.0 + 0.4 for r in steps[:-1])  # lane term <= 1, progress <= 12 m/s / 30


def test_same_seed_same_episode_bit_for_bit(trace):
    def digest() -> str:
        env = make(trace)
        rng = np.random.default_rng(7)
        obs, info = env.reset(seed=11)
        h = hashlib.sha1(obs.tobytes())
        for _ in range(60):
            obs, reward, terminated, truncated, info = env.step(rng.uniform(-0.02, 0.02, 1).astype(np.float32))
            h.update(obs.tobytes())
            h.update(repr((reward, info["lead_gap_m"], info["lead_speed_mps"])).encode())
            if terminated or truncated:
                obs, info = env.reset()
        return h.hexdigest()

    assert digest() == digest()


@pytest.mark.parametrize(("setting", "message"), [
    ({"lead_speed_fraction": [0.5, 1.0]}, "lead_speed_fraction: [0.5, 1.0] must stay below 1"),
    ({"lead_gap_m": [30.0, 20.0]}, "lead_gap_m: [30.0, 20.0] must be a range"),
    ({"pass_margin_m": 2.0}, "pass_margin_m: 2.0 is out of range"),
    ({"road_width": 4.0}, "road_width: unknown key"),
])
def test_bad_settings_say_which(trace, setting, message):
    with pytest.raises(ParamsError) as err:
        make(trace, **setting)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_a_short_trace_says_what_to_do(trace, tmp_path):
    short = record_tiny_trace(tmp_path / "short", road="straight", seconds=4.0)
    with pytest.raises(ValueError, match="lower lead_gap_m or min_steps_ahead"):
        make(short)


def test_passing_pays_more_than_lingering_in_the_passing_lane_or_crashing(trace):
    """The reward is well posed: a pass ends the episode, so staying in the passing lane must earn less."""
    from avlib.envs.vista.pursuit import VistaOvertaker

    env = make(trace)
    drivers = {"pass": VistaOvertaker(), "linger": VistaOvertaker(clearance_m=1e6),
               "crash": policy_for("lane_follower", "vista_overtake")}
    returns = {name: [drive_baseline(env, driver, seed) for seed in range(8)] for name, driver in drivers.items()}
    assert {r["terminal"] for r in returns["linger"]} <= {"route_end", "time_limit"}
    mean = {name: np.mean([r["return"] for r in rs]) for name, rs in returns.items()}
    assert mean["pass"] > mean["linger"] + 50.0 and mean["pass"] > mean["crash"] + 50.0, mean
