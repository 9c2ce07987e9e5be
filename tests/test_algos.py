"""Returns and advantages against naive loops; the buffer's bootstrap rules; the algorithm registry."""

from __future__ import annotations

import numpy as np
import pytest

from avlib.algos import ALGORITHMS, create_algorithm
from avlib.algos.buffer import RolloutBuffer
from avlib.algos.config import AlgosConfig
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
    assert set(ALGORITHMS) == {"reinforce", "a2c", "ppo"}
    with pytest.raises(ValueError, match="unknown algorithm"):
        create_algorithm("dqn", None, AlgosConfig(), 1e-4)  # type: ignore[arg-type]


@pytest.mark.parametrize(("n", "size", "lengths"), [(128, 32, [32] * 4), (33, 32, [33]), (34, 32, [32, 2]), (1, 32, [1]),
                                                    (65, 32, [32, 33])])
def test_ppo_minibatches_cover_everything_without_singletons(n: int, size: int, lengths: list[int]) -> None:
    from avlib.algos.ppo import minibatches

    slices = minibatches(n, size)
    assert [s.stop - s.start for s in slices] == lengths
    assert slices[0].start == 0 and slices[-1].stop == n
