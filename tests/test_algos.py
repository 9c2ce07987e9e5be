"""Returns and advantages against naive loops; the buffer's bootstrap rules; the algorithm registry."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from avlib.algos import ALGORITHMS, AlgosConfig, create_algorithm
from avlib.algos.buffer import RolloutBuffer
from avlib.algos.returns import discounted_returns, gae


def _naive_returns(rewards: np.ndarray, ends: np.ndarray, gamma: float) -> np.ndarray:
    T, N = rewards.shape
    out = np.zeros((T, N))
    for n in range(N):
        for t in range(T):
            g, k = 0.0, t
            while k < T:
                g += gamma ** (k - t) * rewards[k, n]
                if ends[k, n]:
                    break
                k += 1
            out[t, n] = g
    return out


def _naive_gae(r, v, nv, term, ends, gamma, lam):
    T, N = r.shape
    adv = np.zeros((T, N))
    for n in range(N):
        for t in range(T):
            total, k, w = 0.0, t, 1.0
            while k < T:
                delta = r[k, n] + gamma * (1 - term[k, n]) * nv[k, n] - v[k, n]
                total += w * delta
                if ends[k, n]:
                    break
                w *= gamma * lam
                k += 1
            adv[t, n] = total
    return adv


def _rollout(seed: int, T: int = 17, N: int = 3):
    rng = np.random.default_rng(seed)
    r, v, nv = rng.normal(size=(T, N)), rng.normal(size=(T, N)), rng.normal(size=(T, N))
    term = (rng.random((T, N)) < 0.15).astype(float)
    trunc = ((rng.random((T, N)) < 0.1) & (term == 0)).astype(float)
    return r, v, nv, term, np.maximum(term, trunc)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_discounted_returns_match_naive_loop(seed: int) -> None:
    r, _, _, _, ends = _rollout(seed)
    np.testing.assert_allclose(discounted_returns(r, ends, 0.95), _naive_returns(r, ends, 0.95), rtol=1e-12)


@pytest.mark.parametrize(("seed", "lam"), [(0, 0.9), (1, 1.0), (2, 0.0), (3, 0.5)])
def test_gae_matches_naive_loop(seed: int, lam: float) -> None:
    r, v, nv, term, ends = _rollout(seed)
    adv, ret = gae(r, v, nv, term, ends, 0.9, lam)
    np.testing.assert_allclose(adv, _naive_gae(r, v, nv, term, ends, 0.9, lam), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ret, adv + v)


def test_gae_lambda_one_with_zero_values_is_monte_carlo() -> None:
    r, _, _, term, ends = _rollout(5)
    zeros = np.zeros_like(r)
    adv, _ = gae(r, zeros, zeros, term, ends, 0.95, 1.0)
    np.testing.assert_allclose(adv, discounted_returns(r, ends, 0.95))


def test_bootstrap_on_truncation_not_on_termination() -> None:
    import torch

    buf = RolloutBuffer()
    obs = torch.zeros(1, 2, 2, 3, dtype=torch.uint8)
    act = torch.zeros(1, 1)
    # Worker 0 terminates at t=0, worker 1 is truncated at t=0 (final value 10); both continue to t=1.
    buf.add(obs.expand(2, -1, -1, -1), act.expand(2, 1), torch.zeros(2), np.array([0.5, 0.5]), np.array([1.0, 1.0]),
            np.array([True, False]), np.array([False, True]), np.array([0.0, 10.0]))
    buf.add(obs.expand(2, -1, -1, -1), act.expand(2, 1), torch.zeros(2), np.array([2.0, 3.0]), np.array([1.0, 1.0]),
            np.array([False, False]), np.array([False, False]), np.array([0.0, 0.0]))
    a = buf.arrays(last_values=np.array([7.0, 8.0]))
    np.testing.assert_array_equal(a["next_values"], [[2.0, 10.0], [7.0, 8.0]])
    adv, ret = gae(a["rewards"], a["values"], a["next_values"], a["terminated"], a["ends"], 0.5, 1.0)
    assert ret[0, 0] == 1.0                   # terminated: no bootstrap, no carry-over from the next episode
    assert ret[0, 1] == 1.0 + 0.5 * 10.0      # truncated: bootstrap from V(final obs)
    assert ret[1, 0] == 1.0 + 0.5 * 7.0       # rollout end: bootstrap from V(last obs)


def test_registry() -> None:
    assert set(ALGORITHMS) == {"reinforce", "a2c", "ppo", "sac", "td3", "ddpg"}
    with pytest.raises(ValueError, match="unknown algorithm"):
        create_algorithm("dqn", None, AlgosConfig(), 1e-4)  # type: ignore[arg-type]


@pytest.mark.parametrize(("n", "size", "lengths"), [(128, 32, [32] * 4), (33, 32, [33]), (34, 32, [32, 2]), (1, 32, [1]),
                                                    (65, 32, [32, 33])])
def test_ppo_minibatches_cover_everything_without_singletons(n: int, size: int, lengths: list[int]) -> None:
    from avlib.algos.ppo import minibatches

    slices = minibatches(n, size)
    assert [s.stop - s.start for s in slices] == lengths
    assert slices[0].start == 0 and slices[-1].stop == n


def _actor_q(n_critics: int = 2, stochastic: bool = True):
    import gymnasium

    from avlib.models import ModelsConfig
    from avlib.models.actor_q import create_actor_q

    cfg = ModelsConfig()
    cfg.cnn.head_hidden = 16
    obs = gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
    act = gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    return create_actor_q("cnn", obs, act, cfg, n_critics, stochastic)


def test_sac_log_prob_is_the_squashed_gaussian_density() -> None:
    from torch.distributions import Normal, TransformedDistribution
    from torch.distributions.transforms import TanhTransform

    torch.manual_seed(0)
    nets = _actor_q()
    with torch.no_grad():
        nets.actor[-1].weight.normal_(0, 0.1)  # a spread of means and deviations, some actions near +-1
        features = torch.randn(256, nets.features_dim)
        torch.manual_seed(1)
        action, logp = nets.sample(features)
        mu, log_std = nets.actor(features).chunk(2, dim=-1)
        dist = TransformedDistribution(Normal(mu, log_std.clamp(-20, 2).exp()), [TanhTransform()])
        expected = dist.log_prob(action.clamp(-1 + 1e-6, 1 - 1e-6)).sum(-1)
    assert action.abs().max() <= 1
    ok = action.abs().max(-1).values < 0.999  # atanh of actions at the edge loses precision in the reference
    torch.testing.assert_close(logp[ok], expected[ok], atol=1e-3, rtol=1e-4)


def test_targets_follow_by_polyak_averaging_and_only_the_critic_trains_the_encoder() -> None:
    torch.manual_seed(0)
    nets = _actor_q(stochastic=False)
    assert not any(p.requires_grad for m in nets.targets() for p in m.parameters())
    before = [p.clone() for p in nets.target_critics.parameters()]
    with torch.no_grad():
        for p in nets.critics.parameters():
            p.add_(1.0)
    nets.soft_update(0.25)
    for b, t, o in zip(before, nets.target_critics.parameters(), nets.critics.parameters(), strict=True):
        torch.testing.assert_close(t, 0.75 * b + 0.25 * o)
    encoder = {id(p) for p in nets.encoder.parameters()}
    assert encoder <= {id(p) for p in nets.critic_parameters()}
    assert not encoder & {id(p) for p in nets.actor.parameters()}


def test_td3_updates_its_actor_every_policy_delay_steps_and_ddpg_every_step() -> None:
    from avlib.algos.replay_buffer import ReplayBatch

    torch.manual_seed(0)
    batch = ReplayBatch(obs=torch.randint(0, 256, (8, 64, 64, 3), dtype=torch.uint8), actions=torch.rand(8, 2) * 2 - 1,
                        rewards=torch.randn(8), next_obs=torch.randint(0, 256, (8, 64, 64, 3), dtype=torch.uint8),
                        terminated=torch.zeros(8))
    for name, delay in (("td3", 2), ("ddpg", 1)):
        cfg = AlgosConfig()
        algo = create_algorithm(name, _actor_q(n_critics=2 if name == "td3" else 1, stochastic=False), cfg, 1e-3)
        rows = [algo.update(batch) for _ in range(4)]
        assert [("actor_loss" in r) for r in rows] == [(k + 1) % delay == 0 for k in range(4)]
        steps = algo.actor_optimizer.state_dict()["state"][0]["step"]
        assert int(steps) == 4 // delay and algo.updates == 4


def test_the_sac_temperature_learns_at_alpha_lr_or_else_at_the_experiments_rate() -> None:
    from avlib.algos.replay_buffer import ReplayBatch

    torch.manual_seed(0)
    batch = ReplayBatch(obs=torch.randint(0, 256, (8, 64, 64, 3), dtype=torch.uint8), actions=torch.rand(8, 2) * 2 - 1,
                        rewards=torch.randn(8), next_obs=torch.randint(0, 256, (8, 64, 64, 3), dtype=torch.uint8),
                        terminated=torch.zeros(8))
    for alpha_lr, expected in ((None, 5e-5), (3e-3, 3e-3)):
        cfg = AlgosConfig()
        cfg.sac.alpha_lr = alpha_lr
        algo = create_algorithm("sac", _actor_q(), cfg, 5e-5)
        assert algo.actor_optimizer.param_groups[0]["lr"] == 5e-5
        before = float(algo.temperature.log_alpha)
        algo.update(batch)
        # Adam's first step moves a parameter by its learning rate (the gradient's sign aside).
        assert abs(float(algo.temperature.log_alpha) - before) == pytest.approx(expected, rel=1e-3)


def test_the_replay_collector_bootstraps_time_limits_and_stores_the_final_observation() -> None:
    """Every stored transition carries the env's own ``terminated`` (a time-limit cut is not terminated, so its value
    bootstraps) and, as its next observation, what the env's step returned: the final observation, not the reset one."""
    import sys
    from pathlib import Path

    import gymnasium

    sys.path.insert(0, str(Path(__file__).parent))
    from test_train import spec_for, tiny_params

    from avlib.train.build import build_learner
    from avlib.train.collect_replay import ReplayCollector
    from avlib.train.envs import make_vector_env

    steps: list[tuple[np.ndarray, bool, bool]] = []

    class Recorded(gymnasium.Wrapper):
        def step(self, action):
            obs, reward, terminated, truncated, info = self.env.step(action)
            steps.append((obs.copy(), bool(terminated), bool(truncated)))
            return obs, reward, terminated, truncated, info

    params = tiny_params()
    params.algos.sac.learning_starts = 49  # what is stored is the question here, not the updates
    spec = spec_for("sac", "cnn", episodes=1, params=params)
    factory, algo = build_learner(spec, torch.device("cpu"))
    collector = ReplayCollector(make_vector_env(lambda: Recorded(factory()), 1, "sync"), algo, spec.seed,
                                torch.device("cpu"))
    try:
        collector.run_episode(0, max_steps=48, continuous=True)
    finally:
        collector.envs.close()
    buffer = collector.buffer
    assert buffer.added == len(steps) == 48
    assert any(truncated for _, _, truncated in steps)  # 12-step time limits within the 48 steps
    for k, (obs, terminated, _) in enumerate(steps):
        assert bool(buffer.terminated[k]) == terminated
        assert np.array_equal(buffer.frames[int(buffer.obs_frame[k]) + 1].numpy(), obs)
