"""The readings of the paper that are parameters: each does what params.yaml says, and the shipped defaults hold.

Steering limit and action box, the two reward variants, episode starts, gradient clipping, PPO's treatment of a
short rollout tail, and Racecar's reward scale following its time limit.
"""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from vista_sim_fixtures import plane_cache, plane_trace  # noqa: F401

from avlib import config
from avlib.envs import RACECAR_LANE, VISTA_LANE, VISTA_OBSTACLE

STRAIGHT_KAPPA_OVER_LIMIT = 0.08
"""A curvature beyond the 130-degree steering-wheel limit (0.0560 1/m) but inside VISTA's controller range."""


@pytest.fixture
def trace(plane_cache: Path) -> Path:  # noqa: F811
    return plane_cache


def make(env_id: str, trace: Path, **task) -> gym.Env:
    return gym.make(env_id, trace_paths=[trace], **task)


def drive(env: gym.Env, kappa: float, seed: int = 0, steps: int = 1000) -> tuple[list[float], dict]:
    env.reset(seed=seed, options={"start_index": 0})
    rewards = []
    for _ in range(steps):
        _, r, term, trunc, info = env.step(np.array([kappa], np.float32))
        rewards.append(r)
        if term or trunc:
            break
    return rewards, info


def test_an_untrained_policy_with_the_shipped_params_drives_at_least_50_steps(trace: Path) -> None:
    from avlib.models import create_policy
    from avlib.train import run_spec
    from avlib.train.envs import ActionScaler, env_factory

    params = config.load()
    spec = run_spec(params, VISTA_OBSTACLE, "ppo", "cnn", 0, episodes=1, traces=[trace])
    env = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)()
    torch.manual_seed(0)
    policy = create_policy("cnn", env.observation_space, env.action_space, spec.models).eval()
    scaler, lengths = ActionScaler(env.action_space), []
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        for t in range(1, 400):  # noqa: B007 - t is the episode length after the loop
            with torch.no_grad():
                mu, sigma, _ = policy(torch.from_numpy(obs[None]))
            obs, _, term, trunc, info = env.step(scaler((mu + sigma * torch.randn_like(mu)).numpy()[0]))
            if term or trunc:
                break
        lengths.append(t)
    assert np.median(lengths) >= 50, (lengths, info["terminal"])


def test_uniform_warm_up_ends_most_episodes_at_their_first_step(trace: Path) -> None:
    """SB3's off-policy warm-up (uniform over the controller box) mostly asks for a curvature beyond the steering
    limit, so its episodes end at once: why ``algos.sac.warmup`` defaults to ``policy``."""
    from avlib.bench.readings import UniformPolicy

    env = make(VISTA_OBSTACLE, trace)
    policy = UniformPolicy(env, 0)
    lengths = []
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        for t in range(1, 400):  # noqa: B007 - t is the episode length after the loop
            obs, _, term, trunc, info = env.step(policy(env, obs))
            if term or trunc:
                break
        lengths.append(t)
        assert info["terminal"] in ("max_rotation", "out_of_lane", "crash"), info["terminal"]
    assert np.median(lengths) <= 2 and lengths.count(1) >= 10, lengths


def test_steering_wheel_reading_ends_at_once_beyond_the_limit_and_heading_reading_does_not(trace: Path) -> None:
    _, info = drive(make(VISTA_LANE, trace), STRAIGHT_KAPPA_OVER_LIMIT, steps=1)
    assert info["terminal"] == "max_rotation"
    rewards, info = drive(make(VISTA_LANE, trace, rotation_limit="heading"), STRAIGHT_KAPPA_OVER_LIMIT)
    assert len(rewards) > 5 and info["terminal"] in ("max_rotation", "out_of_lane")
    if info["terminal"] == "max_rotation":
        assert abs(info["yaw_rad"]) > math.radians(18.0)


def test_the_steering_limit_box_holds_no_terminating_action(trace: Path) -> None:
    controller = make(VISTA_LANE, trace)
    limit = make(VISTA_LANE, trace, action_box="steering_limit")
    assert controller.action_space.high[0] == pytest.approx(0.3351, abs=1e-4)
    assert limit.action_space.high[0] == pytest.approx(0.05597, abs=1e-5)
    rewards, info = drive(limit, float(limit.action_space.high[0]))  # full lock, clipped to the limit exactly
    assert info["terminal"] == "out_of_lane" and len(rewards) > 5


def test_well_posed_reward_ignores_an_obstacle_off_the_road_and_charges_a_crash(trace: Path) -> None:
    off_road = {"obstacle_distance_m": (20.0, 20.0), "obstacle_lateral_m": (3.5, 3.5)}  # 1.5-2.5 m right of the edge
    paper, _ = drive(make(VISTA_OBSTACLE, trace, **off_road), 0.0, steps=120)
    posed, info = drive(make(VISTA_OBSTACLE, trace, reward="well_posed", **off_road), 0.0, steps=120)
    assert info["obstacle_distance_m"] < -5.0  # drove past it
    assert min(paper) < -1.0  # the paper's reading charges the 5 m buffer's reach off the road
    assert posed == pytest.approx([1.0] * len(posed))  # on the recorded path, nothing on the road: full lane reward
    ahead = {"obstacle_distance_m": (20.0, 20.0), "obstacle_lateral_m": (0.0, 0.0)}
    paper, info_p = drive(make(VISTA_OBSTACLE, trace, **ahead), 0.0)
    posed, info_w = drive(make(VISTA_OBSTACLE, trace, reward="well_posed", **ahead), 0.0)
    assert info_p["terminal"] == info_w["terminal"] == "crash"
    assert paper[-1] == 0.0 and posed[-1] == -100.0


def test_starts_leave_the_configured_road_ahead(trace: Path) -> None:
    env = make(VISTA_LANE, trace).unwrapped
    path = env.routes[0].paths[0]
    rng = np.random.default_rng(0)
    starts = [env._starts.sample(rng)[2] for _ in range(200)]
    assert min(path.times[-1] - path.times[s] for s in starts) >= 150 / 30.0
    assert max(path.times[-1] - path.times[s] for s in starts) > 5.5
    with pytest.raises(ValueError, match="min_steps_ahead"):
        make(VISTA_LANE, trace, min_steps_ahead=100_000)


def test_racecar_evaluation_starts_differ_by_seed_and_grid_stays_fixed() -> None:
    from avlib.envs.racecar.env import RacecarLaneEnv

    env = RacecarLaneEnv(image_size=16)
    try:
        poses = []
        for seed in (1, 2):
            env.reset(seed=seed)
            poses.append(np.asarray(env.car_pose()[0]))
        assert np.linalg.norm(poses[0] - poses[1]) > 1e-3
        grid = []
        for seed in (1, 2):
            env.reset(seed=seed, options={"mode": "grid"})
            grid.append(np.asarray(env.car_pose()[0]))
        np.testing.assert_array_equal(grid[0], grid[1])
    finally:
        env.close()


def test_racecar_reward_scale_follows_the_task_time_limit_not_the_profile_cap() -> None:
    from avlib.train import run_spec
    from avlib.train.envs import env_factory

    params = config.load(profile="quick")  # caps episodes at 100 steps
    params.envs["racecar"].max_episode_steps = 2000
    params.envs["racecar"].image_size = 16
    spec = run_spec(params, RACECAR_LANE, "a2c", "cnn", 0, episodes=1)
    env = env_factory(spec.env_id, spec.env_kwargs, spec.max_episode_steps)()
    try:
        assert env.spec.max_episode_steps == 100
        core = env.unwrapped
        assert core.cfg.max_episode_steps == 2000
        assert core.distance_reward == pytest.approx(core.track.length / 2000)
    finally:
        env.close()


def test_only_the_ac_vit_clips_gradients_by_default() -> None:
    from avlib.train import run_spec

    params = config.load()
    assert params.models.clip_grad == ["vit"]
    clips = {(e.algo, e.model): run_spec(params, VISTA_OBSTACLE, e.algo, e.model, 0, episodes=1).clip_grad
             for e in params.suite_experiments("vista_text")}  # the top level's (the paper suite overrides models)
    assert clips == {("reinforce", "cnn"): False, ("a2c", "cnn"): False, ("ppo", "cnn"): False,
                     ("a2c", "vit"): True, ("ppo", "vit"): True}


@pytest.mark.parametrize("clip", [False, True])
def test_an_unclipped_update_steps_on_the_raw_gradient(clip: bool) -> None:
    from avlib.algos import AlgosConfig, create_algorithm

    torch.manual_seed(0)
    policy = torch.nn.Linear(4, 2)
    algo = create_algorithm("reinforce", policy, AlgosConfig(), 1e-3, clip_grad=clip)
    seen = []
    step = algo.optimizer.step
    algo.optimizer.step = lambda: (seen.append(torch.nn.utils.get_total_norm([p.grad for p in policy.parameters()])),
                                   step())
    loss = (1000.0 * policy(torch.ones(3, 4))).sum()
    norm = algo.step(loss)
    assert norm > 100.0
    assert float(seen[0]) == pytest.approx(2.0 if clip else norm, rel=1e-5)


@pytest.mark.parametrize(("episode_end", "all_full"), [("carry", True), ("update", False)])
def test_ppo_carries_a_short_tail_into_the_next_update(tmp_path: Path, episode_end: str, all_full: bool) -> None:
    from image_env import ENV_ID

    from avlib.train import Trainer, run_spec

    params = config.load()
    params.models.cnn.head_hidden = 16
    params.algos.ppo.n_steps, params.algos.ppo.epochs, params.algos.ppo.minibatch_size = 8, 1, 4
    params.algos.ppo.episode_end = episode_end
    spec = run_spec(params, ENV_ID, "ppo", "cnn", 0, episodes=6,
                    env_kwargs={"height": 64, "width": 64, "max_steps": 11})
    trainer = Trainer(spec, tmp_path / "run", device="cpu")
    sizes, update = [], trainer.algo.update
    trainer.algo.update = lambda batch: (sizes.append(len(batch)), update(batch))[1]
    trainer.run(progress=False)
    assert sizes and (all(n == 8 for n in sizes) == all_full)
