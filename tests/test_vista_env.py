"""The VISTA-style environments on tiny traces: API, determinism, terminal causes, reward, errors."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from vista_sim_fixtures import psnr, write_plane_trace

from avlib.envs import VISTA_LANE, VISTA_OBSTACLE, register_envs
from avlib.envs.vista.obstacle import footprint
from avlib.envs.vista.reward import overlap_fraction
from avlib.envs.vista.routes import NoTracesError

register_envs()


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 96 m straight flat-road drive at 12 m/s (240 frames, 100x160), frame cache in a temporary folder."""
    from avlib import paths

    root = tmp_path_factory.mktemp("vista_env")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(paths, "DATA", root / "data")
        path = write_plane_trace(root / "plane", n=240)
        yield path


@pytest.fixture(autouse=True)
def _cache(trace: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from avlib import paths

    monkeypatch.setattr(paths, "DATA", trace.parent / "data")


def make(env_id: str, trace: Path, **kwargs) -> gym.Env:
    return gym.make(env_id, trace_paths=[trace], **kwargs)


@pytest.mark.parametrize("env_id", [VISTA_OBSTACLE, VISTA_LANE])
@pytest.mark.parametrize("obs", ["cnn", "vit"])
def test_check_env(trace, env_id, obs):
    from gymnasium.utils.env_checker import check_env

    env = make(env_id, trace, obs=obs, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    assert env.observation_space.shape == ((70, 310, 3) if obs == "cnn" else (144, 144, 3))
    obs0, info = env.reset(seed=1)
    assert obs0.dtype == np.uint8 and info["terminal"] is None and info["completion"] == 0.0
    assert env.render().shape == (400, 640, 3)
    assert set(env.unwrapped.step_timings) == {"dynamics", "synthesis", "obstacle", "reward"}


def _episode(env: gym.Env, seed: int, steps: int = 40) -> list:
    rng = np.random.default_rng(seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        step = env.step(rng.uniform(-0.03, 0.03, 1).astype(np.float32))
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def test_same_seed_same_episode_bit_for_bit(trace):
    a, b = (_episode(make(VISTA_OBSTACLE, trace), seed=7) for _ in range(2))
    assert len(a) == len(b)
    for sa, sb in zip(a, b, strict=True):
        assert sa[0].tobytes() == sb[0].tobytes()
        assert repr(sa[1:]) == repr(sb[1:])
    c = _episode(make(VISTA_OBSTACLE, trace), seed=8)
    assert repr(c[0][1]) != repr(a[0][1])


def _drive(env: gym.Env, action: float, limit: int = 400, **reset) -> tuple[list[float], dict, bool, bool]:
    env.reset(seed=0, **reset)
    rewards = []
    for _ in range(limit):
        _, r, term, trunc, info = env.step(np.array([action], np.float32))
        rewards.append(r)
        if term or trunc:
            return rewards, info, term, trunc
    raise AssertionError("episode did not end")


def test_max_rotation(trace):
    # 0.06 1/m is a 134 degree steering-wheel angle: over the paper's 130.
    rewards, info, term, _ = _drive(make(VISTA_LANE, trace), 0.06)
    assert term and info["terminal"] == "max_rotation" and rewards == [0.0]


def test_out_of_lane(trace):
    rewards, info, term, _ = _drive(make(VISTA_LANE, trace), -0.05, options={"start_index": 0})
    assert term and info["terminal"] == "out_of_lane" and info["lateral_m"] > 2.0
    assert rewards[-1] == 0.0 and all(0.0 <= r <= 1.0 for r in rewards)


def test_crash(trace):
    env = make(VISTA_OBSTACLE, trace, obstacle_distance_m=(20.0, 20.0), obstacle_lateral_m=(0.0, 0.0))
    rewards, info, term, _ = _drive(env, 0.0, options={"start_index": 0})
    assert term and info["terminal"] == "crash" and rewards[-1] == 0.0
    assert min(rewards) < -1.0  # the dilated-overlap penalty bites before the crash
    assert 0.0 < info["obstacle_distance_m"] < 5.5


def test_route_end_and_completion(trace):
    rewards, info, term, _ = _drive(make(VISTA_LANE, trace), 0.0)
    assert term and info["terminal"] == "route_end" and info["completion"] == pytest.approx(1.0, abs=0.01)
    assert rewards[:-1] == pytest.approx([1.0] * (len(rewards) - 1))


def test_time_limit_is_truncation(trace):
    _, info, term, trunc = _drive(make(VISTA_LANE, trace, max_episode_steps=5), 0.0)
    assert trunc and not term and info["terminal"] is None
    env = VistaLaneEnvDirect(trace, max_episode_steps=3)
    rewards, info, term, trunc = _drive(env, 0.0)
    assert trunc and not term and len(rewards) == 3
    # A limit set through make is the TimeLimit's alone: the config default (1000) must not cut it short.
    long_env = make(VISTA_LANE, trace, max_episode_steps=2000)
    assert long_env.unwrapped._time_limit is None and long_env.spec.max_episode_steps == 2000


def VistaLaneEnvDirect(trace: Path, **kwargs) -> gym.Env:  # noqa: N802 - reads like the class it builds
    from avlib.envs.vista.env import VistaLaneEnv

    return VistaLaneEnv(trace_paths=[trace], **kwargs)


def test_reward_equals_the_formula_along_an_episode(trace):
    env = make(VISTA_OBSTACLE, trace, obstacle_distance_m=(25.0, 25.0), obstacle_lateral_m=(2.5, 2.5))
    env.reset(seed=0, options={"start_index": 0})
    core = env.unwrapped
    penalised = 0
    for i in range(120):
        _, r, term, trunc, info = env.step(np.array([0.01 if i < 30 else -0.01], np.float32))
        if term:
            assert r == 0.0
            break
        ego = footprint(core._ego, 5.0, 2.0)
        overlap = overlap_fraction(ego, core._obstacle.footprint, 5.0)
        assert r == pytest.approx(1.0 - (info["lateral_m"] / 2.0) ** 2 - 10.0 * overlap, abs=1e-9)
        penalised += overlap > 0
    assert penalised > 5


def test_zero_offset_observation_is_the_recorded_frame(tmp_path):
    """Driving the recorded path, the observation is the decoded 400x640 frame's ROI (PSNR >= 35 dB)."""
    from vista_fixtures import write_tiny_trace

    from avlib.envs.vista.trace import Trace

    path = write_tiny_trace(tmp_path / "full", n=40, size=(400, 640), speed=10.0)
    env = make(VISTA_LANE, path, min_steps_ahead=5)  # a 1.3 s trace
    obs, info = env.reset(seed=0, options={"start_index": 2})
    decoded = Trace.load(path).frames()
    assert np.array_equal(obs, decoded[info["frame"]][190:260, 176:486])
    for _ in range(15):
        obs, _, term, _, info = env.step(np.array([0.0], np.float32))
        assert abs(info["lateral_m"]) < 1e-9
        assert psnr(obs, np.asarray(decoded[info["frame"]][190:260, 176:486])) >= 35.0
        if term:
            break


def test_bad_input_errors(trace, tmp_path, monkeypatch):
    from avlib import paths
    from avlib.schema import ParamsError

    env = make(VISTA_LANE, trace)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not a finite curvature"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="exactly one value"):
        env.step(np.zeros(2, np.float32))
    _, _, _, _, info = env.step(np.array([5.0], np.float32))  # clipped to the bound, then too much rotation
    assert info["terminal"] == "max_rotation"
    with pytest.raises(ValueError, match="start_index"):
        env.reset(options={"start_index": 10_000})
    with pytest.raises(ValueError, match="not supported"):
        env.reset(options={"frame": 3})
    with pytest.raises(ParamsError, match="road_width"):
        make(VISTA_LANE, trace, road_width=-1.0)
    with pytest.raises(ValueError, match="obs="):
        make(VISTA_LANE, trace, obs="rgb")
    monkeypatch.setattr(paths, "TRACES", tmp_path / "none")
    with pytest.raises(NoTracesError, match="dvc repro trace_prep"):
        gym.make(VISTA_LANE)


def test_default_traces_are_found_under_data_traces(trace, tmp_path, monkeypatch):
    import shutil

    from avlib import paths
    from avlib.envs.vista.routes import find_traces

    root = tmp_path / "traces"
    shutil.copytree(trace, root / "road_a")
    shutil.copytree(trace, root / "raw" / "real_b")
    (root / "raw" / "notes").mkdir()
    monkeypatch.setattr(paths, "TRACES", root)
    assert [p.name for p in find_traces()] == ["real_b", "road_a"]
    env = gym.make(VISTA_LANE)
    assert [r.name for r in env.unwrapped.routes] == ["real_b", "road_a"]


def test_starts_leave_room_for_the_obstacle(trace):
    from avlib.envs.vista.routes import StartSampler, _frame_weights

    env = make(VISTA_OBSTACLE, trace).unwrapped
    rng = np.random.default_rng(0)
    path = env.routes[0].paths[0]
    starts = [env._starts.sample(rng)[2] for _ in range(300)]
    assert all(path.arc[-1] - path.arc[s] >= 65.0 for s in starts) and len(set(starts)) > 20
    assert not StartSampler(env.routes, 1e6)
    w = _frame_weights(np.array([0.0] * 90 + [0.05] * 10))
    assert w[-1] > 50 * w[0]  # VISTA's default mode favours the rare curvature


def test_step_after_termination_raises_until_reset(trace):
    env = make(VISTA_LANE, trace).unwrapped
    env.reset(seed=0)
    _, _, term, _, info = env.step(np.array([0.06], np.float32))  # over the steering-wheel limit
    assert term and info["terminal"] == "max_rotation"
    with pytest.raises(RuntimeError, match=r"^the episode has ended \(max_rotation\); call reset\(\)$"):
        env.step(np.zeros(1, np.float32))
    env.reset(seed=1)
    assert env.step(np.zeros(1, np.float32))[2] is False
