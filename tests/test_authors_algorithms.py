"""The authors' algorithm settings, rows and networks (DRIVE-Sim, see ``../shared/reference/authors.md``), each
checked against its definition: PPO's chunks and epochs, the smooth-L1 critic, advantages recomputed every epoch,
REINFORCE's subset, gradient clipping on and off."""

from __future__ import annotations

from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from test_train import read_rows, spec_for, tiny_params

from avlib.algos import create_algorithm
from avlib.algos.buffer import RolloutBuffer
from avlib.algos.on_policy import critic_loss
from avlib.algos.ppo import PPO
from avlib.algos.reinforce import Reinforce
from avlib.models import create_policy
from avlib.train import train

OBS = gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
ACT = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)


@pytest.fixture(autouse=True, scope="module")
def _one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def authors_ppo(params):
    """PPO as the authors' ``minimal_ppo_continuous.py``: chunks of 20, 10 full-batch epochs."""
    ppo = params.algos.ppo
    ppo.n_steps, ppo.epochs, ppo.minibatch_size, ppo.episode_end = 20, 10, 20, "update"
    ppo.gamma = ppo.gae_lambda = 0.9
    ppo.ent_coef, ppo.vf_coef, ppo.normalize_advantage = 0.01, 1.0, False
    ppo.value_loss, ppo.value_target, ppo.advantages, ppo.grad_clip = "smooth_l1", "td", "every_epoch", "never"
    return params


def test_ppo_updates_every_20_steps_and_at_the_episode_end_with_10_full_batch_epochs(tmp_path: Path,
                                                                                     monkeypatch) -> None:
    sizes: list[int] = []
    steps: list[int] = []
    original = PPO.update

    def spy(self, batch):
        sizes.append(len(batch))
        before = self.updates
        out = original(self, batch)
        steps.append(self.updates - before)
        return out

    monkeypatch.setattr(PPO, "update", spy)
    # A 45-step episode (no lane to leave, the time limit at 45): chunks 20, 20, 5.
    spec = spec_for("ppo", "cnn", episodes=1, params=authors_ppo(tiny_params()), max_steps=45, can_fail=False)
    train(spec, tmp_path / "run", device="cpu", progress=False)
    assert sizes == [20, 20, 5]
    assert steps == [10, 10, 10]  # one optimizer step per epoch: the minibatch is the whole chunk
    row = read_rows(tmp_path / "run" / "episodes.csv")[0]
    assert row["train_steps"] == "45" and row["updates"] == "30"


def test_smooth_l1_critic_loss_on_known_numbers() -> None:
    values = torch.tensor([0.0, 0.5, 3.0, -2.0])
    targets = torch.tensor([0.0, 0.0, 0.0, 0.0])
    # Huber with threshold 1: 0.5 d^2 below 1, |d| - 0.5 above: 0, 0.125, 2.5, 1.5 -> mean 1.03125.
    assert critic_loss("smooth_l1", values, targets).item() == pytest.approx(1.03125)
    assert critic_loss("smooth_l1", values, targets).item() == pytest.approx(
        torch.nn.functional.smooth_l1_loss(values, targets).item())
    assert critic_loss("mse", values, targets).item() == pytest.approx((0 + 0.25 + 9 + 4) / 4)


def _policy(algo: str):
    params = tiny_params()
    torch.manual_seed(0)
    return params, create_policy("cnn", OBS, ACT, params.models, algo=algo)


def _rollout(policy, terminated_at: int, T: int = 6) -> tuple[RolloutBuffer, torch.Tensor]:
    """A one-worker rollout of ``T`` steps whose episode terminates at step ``terminated_at`` and goes on after it."""
    gen = torch.Generator().manual_seed(1)
    obs = torch.randint(0, 256, (T + 1, 1, 64, 64, 3), dtype=torch.uint8, generator=gen)
    buffer = RolloutBuffer()
    rewards = np.linspace(0.2, 0.9, T)
    for t in range(T):
        with torch.no_grad():
            mu, sigma, value = policy(obs[t])
        action = mu + sigma * 0.3
        buffer.add(obs[t], action, torch.zeros(1), value.numpy(), rewards[t:t + 1], np.array([t == terminated_at]),
                   np.array([False]), np.zeros(1))
    return buffer, obs[T]


def _authors_advantages(v: np.ndarray, v_last: float, rewards: np.ndarray, done: np.ndarray, gamma: float,
                        lam: float) -> tuple[np.ndarray, np.ndarray]:
    """The authors' ``train_net`` loop: td = r + gamma V(s') (1 - done), delta = td - V(s), advantages accumulated
    backwards with gamma lambda (the chunk holds the end of one episode and the start of the next)."""
    T = len(rewards)
    nxt = np.append(v[1:], v_last)
    td = rewards + gamma * nxt * (1 - done)
    adv, running = np.zeros(T), 0.0
    for t in range(T - 1, -1, -1):
        running = td[t] - v[t] + gamma * lam * running * (1 - done[t])
        adv[t] = running
    return adv, td


def test_ppo_recomputes_advantages_and_td_targets_with_the_current_critic_every_epoch(monkeypatch) -> None:
    params, policy = _policy("ppo")
    cfg = authors_ppo(params).algos.ppo
    cfg.epochs = 3
    algo = create_algorithm("ppo", policy, params.algos, 1e-3)
    buffer, last_obs = _rollout(policy, terminated_at=2)
    steps = buffer.steps()
    batch = buffer.batch(*algo.targets(buffer, np.zeros(1)), torch.device("cpu"), last_obs=last_obs)
    seen: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    original = PPO.recompute_targets

    def spy(self, b):
        with torch.no_grad():
            v = self.policy(b.obs)[2].double().numpy()
            v_last = float(self.policy(b.last_obs)[2].double())
        expected = _authors_advantages(v, v_last, steps["rewards"][:, 0], steps["terminated"][:, 0].astype(float),
                                       cfg.gamma, cfg.gae_lambda)
        original(self, b)
        seen.append((b.advantages.double().numpy(), b.returns.double().numpy(), *expected))

    monkeypatch.setattr(PPO, "recompute_targets", spy)
    algo.update(batch)
    assert len(seen) == 3
    for adv, ret, want_adv, want_td in seen:
        np.testing.assert_allclose(adv, want_adv, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(ret, want_td, rtol=1e-5, atol=1e-6)
    assert not np.allclose(seen[0][0], seen[2][0])  # the critic moved between epochs, and so did the advantages


def test_ppo_critic_reports_the_smooth_l1_loss_of_its_targets() -> None:
    params, policy = _policy("ppo")
    cfg = authors_ppo(params).algos.ppo
    cfg.epochs, cfg.advantages, cfg.value_target = 1, "once", "gae"
    algo = create_algorithm("ppo", policy, params.algos, 1e-3)
    buffer, last_obs = _rollout(policy, terminated_at=9)
    batch = buffer.batch(*algo.targets(buffer, np.zeros(1)), torch.device("cpu"), last_obs=last_obs)
    with torch.no_grad():
        values = policy(batch.obs)[2]
    stats = algo.update(batch)  # one epoch, one full batch: the loss is taken before the step
    assert stats["value_loss"] == pytest.approx(torch.nn.functional.smooth_l1_loss(values, batch.returns).item(),
                                                rel=1e-5)


@pytest.mark.parametrize(("grad_clip", "listed", "clips"), [("network", True, True), ("network", False, False),
                                                            ("always", False, True), ("never", True, False)])
def test_grad_clip_always_never_or_as_models_clip_grad_says(monkeypatch, grad_clip: str, listed: bool,
                                                           clips: bool) -> None:
    params, policy = _policy("ppo")
    params.algos.ppo.grad_clip, params.algos.ppo.epochs = grad_clip, 1
    calls: list[float] = []
    original = torch.nn.utils.clip_grad_norm_
    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", lambda p, m, *a, **k: calls.append(m) or original(p, m))
    algo = create_algorithm("ppo", policy, params.algos, 1e-3, clip_grad=listed)
    buffer, last_obs = _rollout(policy, terminated_at=9)
    algo.update(buffer.batch(*algo.targets(buffer, np.zeros(1)), torch.device("cpu"), last_obs=last_obs))
    assert bool(calls) == clips


def test_reinforce_updates_on_a_random_subset_of_at_most_max_transitions(monkeypatch) -> None:
    params, policy = _policy("reinforce")
    params.algos.reinforce.max_transitions = 4
    algo = create_algorithm("reinforce", policy, params.algos, 1e-3)
    buffer, _ = _rollout(policy, terminated_at=9, T=10)
    advantages, _ = algo.targets(buffer, np.zeros(1))
    # The returns are normalised over the whole episode before the subset is drawn.
    assert advantages.mean() == pytest.approx(0.0, abs=1e-9) and advantages.std() == pytest.approx(1.0, rel=1e-6)
    batch = buffer.batch(advantages, advantages, torch.device("cpu"))
    seen: list[torch.Tensor] = []
    original = Reinforce.evaluate_actions
    monkeypatch.setattr(Reinforce, "evaluate_actions", lambda self, o, a: seen.append(o) or original(self, o, a))
    algo.update(batch)
    assert [len(o) for o in seen] == [4]
    rows = {bytes(o.numpy()) for o in batch.obs}
    assert all(bytes(o.numpy()) in rows for o in seen[0])  # transitions of the episode, none twice
    assert len({bytes(o.numpy()) for o in seen[0]}) == 4
    seen.clear()
    params.algos.reinforce.max_transitions = 300
    algo.update(batch)  # an episode shorter than the limit updates on all of it
    assert [len(o) for o in seen] == [10]


def test_params_yaml_keeps_todays_algorithm_settings() -> None:
    params = tiny_params()
    ppo = params.algos.ppo
    assert (ppo.value_loss, ppo.value_target, ppo.advantages, ppo.grad_clip) == ("mse", "gae", "once", "network")
    assert (params.algos.a2c.value_loss, params.algos.a2c.grad_clip) == ("mse", "network")
    assert (params.algos.reinforce.max_transitions, params.algos.reinforce.grad_clip) == (None, "network")
