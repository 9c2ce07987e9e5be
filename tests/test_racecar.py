"""avlib/RacecarLane-v0: API, determinism, reward, terminations, scripted laps, isolation of envs."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from avlib.envs.racecar.driver import PurePursuit, drive
from avlib.envs.racecar.env import RacecarLaneEnv
from avlib.envs.racecar.track import SHAPES


def small_env(**kw) -> RacecarLaneEnv:
    kw = {"track": "ring", "image_size": 32, **kw}
    return RacecarLaneEnv(**kw)


def rollout(env: RacecarLaneEnv, seed: int, steps: int, options: dict | None = None) -> list:
    """Observations, rewards and infos of ``steps`` steps of seeded random actions."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed, options=options)
    out = [obs]
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-0.3, 0.3, size=env.action_space.shape).astype(np.float32))
        out.append((obs, r, term, trunc, info))
        if term or trunc:
            break
    return out


def assert_same(a: list, b: list) -> None:
    assert len(a) == len(b)
    np.testing.assert_array_equal(a[0], b[0])
    for (oa, *ra), (ob, *rb) in zip(a[1:], b[1:], strict=True):
        np.testing.assert_array_equal(oa, ob)
        assert ra == rb


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = small_env(render_mode="rgb_array", render_size=(24, 32))
    check_env(env, skip_render_check=False)
    frame = env.render()
    assert frame.shape == (24, 32, 3) and frame.dtype == np.uint8
    env.close()


def test_registered_and_spaces():
    env = gymnasium.make("avlib/RacecarLane-v0", track="oval", image_size=32, control="steer_motor")
    obs, info = env.reset(seed=0)
    assert obs.shape == (32, 32, 3) and obs.dtype == np.uint8
    assert env.action_space.shape == (2,)
    assert set(info) >= {"terminal", "completion", "progress", "lap", "lateral_m", "wall_collision"}
    env.close()


def test_same_seed_same_episode_bit_for_bit():
    a, b = small_env(), small_env()
    first = rollout(a, 5, 80, {"mode": "random"})
    assert_same(first, rollout(b, 5, 80, {"mode": "random"}))
    a.reset(seed=0)
    while not a.step(np.array([1.0], np.float32))[2]:  # an episode that ends at the wall on the same env ...
        pass
    assert_same(first, rollout(a, 5, 80, {"mode": "random"}))  # ... leaves no trace in the next one
    other = rollout(b, 6, 80, {"mode": "random"})
    assert not np.array_equal(first[0], other[0])
    a.close()
    b.close()


def test_two_envs_in_one_process_do_not_interfere():
    alone = small_env()
    reference = rollout(alone, 1, 50)
    alone.close()
    x, y = small_env(), small_env(track="oval")
    rng = np.random.default_rng(1)
    got = [x.reset(seed=1)[0]]
    y.reset(seed=2)
    for _ in range(50):
        step = x.step(rng.uniform(-0.3, 0.3, size=(1,)).astype(np.float32))
        y.step(np.array([0.7], np.float32))  # y's car drives into its wall meanwhile
        got.append(step)
    assert_same(reference, got)
    x.close()
    y.close()


@pytest.mark.parametrize("shape", SHAPES)
def test_pure_pursuit_laps_every_track(shape):
    env = RacecarLaneEnv(track=shape, image_size=16)
    infos, _ = drive(env, PurePursuit(env))
    assert infos[-1]["terminal"] == "finished" and infos[-1]["completion"] == 1.0
    assert not any(i["wall_collision"] for i in infos)
    progress = np.array([i["progress"] for i in infos])
    completion = np.array([i["completion"] for i in infos])
    assert np.all(np.diff(progress) > 0) and np.all(np.diff(completion) >= 0)
    assert [i["lap"] for i in infos][-1] == 1
    env.close()


def test_inverted_driver_crashes_within_seconds():
    env = small_env(track="austria", off_track_m=None)
    infos, _ = drive(env, PurePursuit(env, invert=True), max_steps=300)
    assert infos[-1]["terminal"] == "crash" and infos[-1]["wall_collision"]
    env.close()


def test_crash_gives_zero_reward_and_ends():
    env = small_env(off_track_m=None)
    env.reset(seed=0)
    for _ in range(400):
        _, reward, term, trunc, info = env.step(np.array([1.0], np.float32))
        if term:
            break
    assert term and not trunc and info["terminal"] == "crash" and reward == 0.0
    env.close()


def test_off_track_ends_before_the_wall():
    env = small_env(off_track_m=0.0)
    env.reset(seed=0)
    for _ in range(400):
        _, reward, term, _, info = env.step(np.array([1.0], np.float32))
        if term:
            break
    assert info["terminal"] == "off_track" and reward == 0.0 and not info["wall_collision"]
    assert abs(info["lateral_m"]) > env.cfg.half_width_m
    env.close()


def test_reverse_driving_earns_no_distance_reward():
    env = small_env()
    env.reset(seed=0, options={"backwards": True})
    rewards, infos = [], []
    for _ in range(60):
        _, r, term, _, info = env.step(np.array([0.0], np.float32))
        rewards.append(r)
        infos.append(info)
        assert not term
    assert infos[-1]["progress"] < 0 and infos[-1]["completion"] == 0.0 and infos[-1]["wrong_way"]
    assert max(rewards) <= 0.0
    env.close()


def test_reward_formula_distance_plus_lane_penalty():
    env = small_env(lane_weight=2.0)
    env.reset(seed=3, options={"mode": "random"})
    c = env.distance_reward
    assert c == pytest.approx(env.track.length / env.cfg.max_episode_steps)
    for _ in range(20):
        _, r, _, _, info = env.step(np.array([0.0], np.float32))
        assert r == pytest.approx(c - 2.0 * c * (info["lateral_m"] / env.cfg.half_width_m) ** 2)
    env.close()
    assert small_env(distance_reward=0.11376564).distance_reward == 0.11376564


def test_time_limit_is_truncation():
    env = small_env(max_episode_steps=5)
    env.reset(seed=0)
    ends = [env.step(np.array([0.0], np.float32))[2:] for _ in range(5)]
    assert not any(term or trunc for term, trunc, _ in ends[:4])
    term, trunc, info = ends[4]
    assert trunc and not term and info["terminal"] == "time_limit"
    env.close()


def test_step_timings_and_bad_actions():
    env = small_env()
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.array([0.0], np.float32))
    assert set(env.step_timings) == {"physics", "camera", "reward"} and all(v > 0 for v in env.step_timings.values())
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="neither a generated shape"):
        RacecarLaneEnv(track="monaco")
    env.close()


def test_homography_ground_matches_pybullet_floor():
    fast, slow = small_env(image_size=64), small_env(image_size=64, ground="pybullet")
    a, _ = fast.reset(seed=0)
    b, _ = slow.reset(seed=0)
    assert np.abs(a.astype(int) - b.astype(int)).mean() < 12.0
    fast.close()
    slow.close()


def test_async_vector_env():
    envs = gymnasium.vector.AsyncVectorEnv([lambda: small_env(image_size=16)] * 2)
    obs, _ = envs.reset(seed=[0, 1])
    assert obs.shape == (2, 16, 16, 3)
    obs, rewards, *_ = envs.step(np.zeros((2, 1), np.float32))
    assert rewards.shape == (2,)
    envs.close()
