"""The authors' algorithm settings, rows and networks (DRIVE-Sim, see ``../shared/reference/authors.md``), each
checked against its definition: PPO's chunks and epochs, the smooth-L1 critic, advantages recomputed every epoch,
REINFORCE's subset, gradient clipping on and off."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from test_train import (
    _one_thread,  # noqa: F401 - the autouse fixture: one torch thread, here too
    read_rows,
    spec_for,
    tiny_params,
)
from vista_sim_fixtures import write_plane_trace

from avlib.algos import create_algorithm
from avlib.algos.buffer import RolloutBuffer
from avlib.algos.on_policy import critic_loss
from avlib.algos.ppo import PPO
from avlib.algos.reinforce import Reinforce
from avlib.models import ModelsConfig, create_policy
from avlib.train import Trainer, loop, train
from avlib.train.collect import RolloutCollector
from avlib.train.envs import env_kwargs

OBS = gymnasium.spaces.Box(0, 255, (64, 64, 3), np.uint8)
ACT = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)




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


def authors_rows(params, test_episodes: int = 1):
    params.protocol.rows, params.protocol.test_episodes = "authors", test_episodes
    return params


def _spy_evaluations(monkeypatch) -> list[tuple[object, dict]]:
    """Every evaluation episode the trainer runs: the action function it was given and what it returned."""
    calls: list[tuple[object, dict]] = []
    original = loop.evaluate_episode

    def spy(factory, policy, seed, device, act=None):
        out = original(factory, policy, seed, device, act=act)
        calls.append((act, out))
        return out

    monkeypatch.setattr(loop, "evaluate_episode", spy)
    return calls


def test_a2c_rows_are_updates_each_followed_by_its_sampled_test_episodes(tmp_path: Path, monkeypatch) -> None:
    calls = _spy_evaluations(monkeypatch)
    params = authors_rows(tiny_params(), test_episodes=2)  # 3 sync workers, an update every 5 vector steps
    spec = spec_for("a2c", "cnn", episodes=3, params=params, max_steps=12, can_fail=False)
    train(spec, tmp_path / "run", device="cpu", progress=False)
    rows = read_rows(tmp_path / "run" / "episodes.csv")
    assert [r["updates"] for r in rows] == ["1", "2", "3"]  # a row per update
    assert [r["env_steps"] for r in rows] == ["15", "30", "45"] and {r["train_steps"] for r in rows} == {"15"}
    # The workers' 12-step episodes run on across updates: all three end in the third update's steps (11-15).
    assert [r["train_episodes"] for r in rows] == ["0", "0", "3"] and rows[0]["train_return"] == ""
    assert len(calls) == 6  # two test episodes after each update
    for k, row in enumerate(rows):
        tests = [out for _, out in calls[2 * k:2 * k + 2]]
        assert float(row["eval_return"]) == pytest.approx(np.mean([t["return"] for t in tests]))
        assert row["eval_terminal"] == "time_limit|time_limit"
    act = calls[0][0]
    assert act is not None  # the algorithm's sampled actions, not the mean
    obs = torch.zeros(1, 64, 64, 3, dtype=torch.uint8)
    assert not torch.equal(act(obs), act(obs))
    meta = json.loads((tmp_path / "run" / "run.json").read_text())
    assert meta["spec"]["protocol"]["rows"] == "authors" and meta["spec"]["protocol"]["test_episodes"] == 2


def test_reinforce_rows_log_one_plus_the_training_return_and_run_no_evaluation(tmp_path: Path, monkeypatch) -> None:
    calls = _spy_evaluations(monkeypatch)
    train(spec_for("reinforce", "cnn", episodes=3, params=authors_rows(tiny_params())), tmp_path / "run",
          device="cpu", progress=False)
    rows = read_rows(tmp_path / "run" / "episodes.csv")
    assert not calls and len(rows) == 3
    for r in rows:
        assert r["train_episodes"] == "1"
        assert float(r["eval_return"]) == pytest.approx(1.0 + float(r["train_return"]))
        assert r["eval_steps"] == r["train_steps"] and r["eval_terminal"] in ("out_of_lane", "time_limit")
        assert 0.0 < float(r["eval_completion"]) <= 1.0


def test_ppo_rows_log_the_training_return_from_the_second_episode_on(tmp_path: Path, monkeypatch) -> None:
    calls = _spy_evaluations(monkeypatch)
    episodes: list[int] = []
    original = RolloutCollector.run_episode
    monkeypatch.setattr(RolloutCollector, "run_episode",
                        lambda self, episode, **kw: episodes.append(episode) or original(self, episode, **kw))
    params = authors_rows(authors_ppo(tiny_params()))
    train(spec_for("ppo", "cnn", episodes=2, params=params), tmp_path / "run", device="cpu", progress=False)
    rows = read_rows(tmp_path / "run" / "episodes.csv")
    assert episodes == [0, 1, 2] and not calls  # episode 0 trains but writes no row
    assert [r["episode"] for r in rows] == ["1", "2"]
    for r in rows:
        assert r["eval_return"] == r["train_return"] and r["eval_steps"] == r["train_steps"]
    first = int(rows[0]["env_steps"]) - int(rows[0]["train_steps"])
    assert first >= 1  # the unlogged episode's steps count in env_steps


def test_rows_authors_refuses_an_algorithm_the_authors_did_not_run(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="protocol.rows: authors has no reading for sac"):
        Trainer(spec_for("sac", "cnn", episodes=1, params=authors_rows(tiny_params())), tmp_path / "run", device="cpu")
    assert not (tmp_path / "run").exists()


def _parameters(name: str, obs: gymnasium.spaces.Box) -> int:
    """The policy's parameter count, counted on PyTorch's meta device (nothing allocated)."""
    with torch.device("meta"):
        policy = create_policy(name, obs, ACT, ModelsConfig())
    return sum(p.numel() for p in policy.parameters())


def test_the_authors_cnn_has_the_parameters_of_its_definition() -> None:
    # Five 3x3 convolutions (weights 9 x in x out, a bias per output) with GroupNorm (a scale and a shift per channel)
    # 3 -> 24 -> 36 -> 48 -> 64 -> 2; the flattened 2 x 70 x 310 into FC 100, FC 100; actor 100 -> 2 (mu and sigma of
    # the one action), critic 100 -> 1.
    convs = [(3, 24), (24, 36), (36, 48), (48, 64), (64, 2)]
    expected = sum(9 * i * o + o + 2 * o for i, o in convs)
    expected += (2 * 70 * 310 * 100 + 100) + (100 * 100 + 100) + (100 * 2 + 2) + (100 + 1)
    assert expected == 4_403_801
    assert _parameters("cnn_authors", gymnasium.spaces.Box(0, 255, (70, 310, 3), np.uint8)) == expected


def test_the_authors_vit_has_the_parameters_of_its_definition() -> None:
    dim, depth, heads, dim_head, mlp, patch_dim = 1024, 6, 16, 64, 2048, 16 * 16 * 3
    inner = heads * dim_head
    embed = 2 * patch_dim + (patch_dim * dim + dim) + 2 * dim  # LayerNorm, Linear, LayerNorm
    block = (2 * dim + dim * 3 * inner + inner * dim  # LayerNorm, bias-free q/k/v and output projections
             + 2 * dim + (dim * mlp + mlp) + (mlp * dim + dim))  # LayerNorm, Linear, GELU, Linear
    expected = embed + depth * block + 2 * dim + (dim * 2 + 2) + (dim + 1)  # final LayerNorm, actor, critic
    assert expected == 51_170_819  # fixed sine-cosine positions and no class token add no parameters
    assert _parameters("vit_authors", gymnasium.spaces.Box(0, 255, (144, 144, 3), np.uint8)) == expected


def test_the_authors_vit_reads_81_tokens_with_fixed_positions_and_linear_heads() -> None:
    cfg = ModelsConfig()
    cfg.vit_authors.dim, cfg.vit_authors.depth, cfg.vit_authors.mlp_dim = 64, 1, 32
    policy = create_policy("vit_authors", gymnasium.spaces.Box(0, 255, (144, 144, 3), np.uint8), ACT, cfg)
    assert policy.encoder.positions.shape == (81, 64)
    assert not any(p is policy.encoder.positions for p in policy.parameters())
    # Token (row 0, column 1): sin(1 w), cos(1 w) for x, then sin(0), cos(0) for y, w_k = 10000^(-k / 15).
    w = 10000.0 ** -(torch.arange(16) / 15)
    want = torch.cat([torch.sin(w), torch.cos(w), torch.zeros(16), torch.ones(16)])
    torch.testing.assert_close(policy.encoder.positions[1], want)
    assert [type(m).__name__ for m in policy.actor] == ["Linear"] and policy.actor[0].in_features == 64
    assert [type(m).__name__ for m in policy.critic] == ["Linear"]
    # A patch is the 16x16x3 block of pixels, row by row: token 9 is the first patch of the second patch row.
    img = torch.arange(144 * 144 * 3, dtype=torch.float32).reshape(1, 144, 144, 3) % 251
    patches = policy.encoder.patches(img)
    assert patches.shape == (1, 81, 768)
    torch.testing.assert_close(patches[0, 9], (img[0, 16:32, 0:16, :] / 255.0).reshape(-1))


def test_the_authors_networks_train_under_the_authors_settings(tmp_path: Path) -> None:
    params = authors_rows(authors_ppo(tiny_params()))
    for model in ("cnn_authors", "vit_authors"):
        spec = spec_for("ppo", model, episodes=1, params=params)
        train(spec, tmp_path / model, device="cpu", progress=False)
        assert len(read_rows(tmp_path / model / "episodes.csv")) == 1


@pytest.fixture(scope="module")
def plane_trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 16 m straight drive (40 frames, 100x160), its frame cache kept aside."""
    from avlib import paths

    root = tmp_path_factory.mktemp("crop_resized")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(paths, "DATA", root / "data")
        yield write_plane_trace(root / "plane", n=40)


def test_the_authors_vit_sees_the_70x310_crop_resized_to_144x144(plane_trace: Path, monkeypatch) -> None:
    import cv2

    from avlib import paths
    from avlib.envs import VISTA_LANE

    monkeypatch.setattr(paths, "DATA", plane_trace.parent / "data")
    params = tiny_params()
    assert env_kwargs("vista", "vit_authors", params)["obs"] == "crop_resized"
    assert env_kwargs("vista", "vit", params)["obs"] == "vit" and env_kwargs("vista", "cnn", params)["obs"] == "cnn"
    crop = gymnasium.make(VISTA_LANE, trace_paths=[plane_trace], obs="cnn", min_steps_ahead=5)
    resized = gymnasium.make(VISTA_LANE, trace_paths=[plane_trace], obs="crop_resized", min_steps_ahead=5)
    assert resized.observation_space.shape == (144, 144, 3)
    for k in range(2):
        a, b = crop.reset(seed=k)[0], resized.reset(seed=k)[0]
        assert a.shape == (70, 310, 3)
        # The authors' helper: cv2.resize(crop, (144, 144)), bilinear, the aspect not kept.
        assert np.array_equal(b, cv2.resize(a, (144, 144), interpolation=cv2.INTER_LINEAR))
        step = [np.zeros(1, np.float32)]
        assert np.array_equal(resized.step(*step)[0], cv2.resize(crop.step(*step)[0], (144, 144)))


def test_an_a2c_run_of_update_rows_resumes_mid_episode_as_if_never_stopped(tmp_path: Path) -> None:
    """The workers' episodes run on across rows (12-step episodes, 5 steps a row): a resume at row 2 replays the
    actions they were sent and goes on with the same rows, workers' episodes and losses as a run never stopped."""
    params = authors_rows(tiny_params())
    whole, split = tmp_path / "whole", tmp_path / "split"
    train(spec_for("a2c", "cnn", episodes=4, params=params), whole, device="cpu", progress=False)
    train(spec_for("a2c", "cnn", episodes=2, params=params), split, device="cpu", progress=False)
    train(spec_for("a2c", "cnn", episodes=4, params=params), split, device="cpu", resume=True, progress=False)
    rows = read_rows(split / "episodes.csv")
    assert [r["updates"] for r in rows] == ["1", "2", "3", "4"] and rows[3]["env_steps"] == "60"
    assert [r["train_episodes"] for r in rows] == ["0", "0", "3", "0"]  # 12-step episodes end across rows
    assert rows == read_rows(whole / "episodes.csv")


def test_a_checkpoints_stream_must_fit_its_workers() -> None:
    from avlib.train.collect import _StreamLog

    state = _StreamLog(4, [np.zeros((3, 1), np.float32)] * 2).state_dict()
    assert len(_StreamLog.from_state(state, 3, (1,)).actions) == 2
    with pytest.raises(ValueError, match=r"its stream's actions \(2, 3, 1\) do not fit 2 workers of action shape"):
        _StreamLog.from_state(state, 2, (1,))
    with pytest.raises(ValueError, match="its stream lacks origin or actions"):
        _StreamLog.from_state({"origin": state["origin"]}, 3, (1,))
