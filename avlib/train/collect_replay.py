"""Lines 4-16 of Algorithm 1 for the off-policy family: one training episode of the exploring policy, every step
stored in the replay buffer, and update rounds on minibatches sampled from it."""

from __future__ import annotations

import time

import numpy as np
import torch

from avlib.algos.off_policy import OffPolicyAlgorithm
from avlib.algos.replay_buffer import ReplayBuffer, available_memory, memory_bytes
from avlib.seeding import train_seeds
from avlib.train.collect import EpisodeStats
from avlib.train.envs import ActionScaler


class ReplayMemoryError(ValueError):
    """The replay buffer asked for would not fit in the memory available."""


class ReplayCollector:
    """Steps the one training worker and updates from replay every ``train_freq`` steps after ``learning_starts``.

    Before ``learning_starts`` environment steps nothing is learnt; the actions come from the untrained actor or,
    with ``warmup: uniform``, uniformly from [-1, 1] (SB3's warm-up). Every episode
    starts from ``reset(seed=...)`` with the seeds of :func:`avlib.seeding.train_seeds`, and the buffer, its position
    and the step count travel in the checkpoint, so a resumed run continues identically.
    """

    def __init__(self, envs: object, algo: OffPolicyAlgorithm, seed: int, device: torch.device) -> None:
        if envs.num_envs != 1:
            raise ValueError(f"{algo.name}: collects with one worker, got {envs.num_envs}")
        self.envs, self.algo, self.seed, self.device = envs, algo, seed, device
        self.scaler = ActionScaler(envs.single_action_space)
        obs_shape = tuple(envs.single_observation_space.shape)
        action_dim = int(envs.single_action_space.shape[0])
        cfg = algo.cfg
        need, free = memory_bytes(cfg.buffer_size, obs_shape, action_dim), available_memory()
        where = f"algos.{algo.name}.buffer_size {cfg.buffer_size}"
        if free is not None and need > free:
            raise ReplayMemoryError(f"{where}: a replay buffer of {cfg.buffer_size} frames of "
                                    f"{'x'.join(map(str, obs_shape))} takes {need / 2**30:.2f} GiB, more than the "
                                    f"{free / 2**30:.2f} GiB available; lower buffer_size")
        print(f"{algo.name}: replay buffer of {cfg.buffer_size} transitions of {'x'.join(map(str, obs_shape))} uint8 "
              f"frames: {need / 2**30:.2f} GiB once full"
              + (f" ({free / 2**30:.1f} GiB available)" if free is not None else ""), flush=True)
        self.buffer = ReplayBuffer(cfg.buffer_size, obs_shape, action_dim)

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore the buffer a checkpoint holds (:meth:`snapshot_state`); one before the first step holds none."""
        if "replay" in state:
            self.buffer.load_state_dict(state["replay"])

    def snapshot(self) -> int:
        """Mark this episode boundary in the buffer (it keeps what later steps overwrite, instead of a full copy)."""
        return self.buffer.mark()

    def snapshot_state(self, snapshot: int) -> dict[str, dict]:
        """The checkpoint keys as they were at the :meth:`snapshot` ``snapshot``."""
        return {"replay": self.buffer.state_dict(at_mark=snapshot)}

    def run_episode(self, episode: int, max_steps: int | None = None, continuous: bool = False) -> EpisodeStats:
        """Collect protocol episode ``episode`` (0-based), updating along the way.

        Args:
            episode: protocol episode index (fixes the worker's reset seed).
            max_steps: stop after this many environment steps (benchmarks); the protocol passes none.
            continuous: keep going through episode ends until ``max_steps`` (benchmarks).
        """
        if continuous and max_steps is None:
            raise ValueError("continuous collection needs max_steps")
        cfg, stats = self.algo.cfg, EpisodeStats()
        self.algo.policy.eval()
        obs, _ = self.envs.reset(seed=train_seeds(self.seed, episode, 1))
        self.buffer.start(obs[0])
        ep_return = 0.0
        t0 = time.perf_counter()
        while True:
            action = self._action(obs)
            next_obs, rewards, terminated, truncated, info = self.envs.step(self.scaler(action))
            done = bool(terminated[0] or truncated[0])
            reward = float(rewards[0])
            self.buffer.add(action[0], reward, bool(terminated[0]), info["final_obs"][0] if done else next_obs[0])
            ep_return += reward
            stats.steps += 1
            if done:
                stats.returns.append(ep_return)
                ep_return = 0.0
                if continuous:  # same-step autoreset: next_obs is the next episode's first
                    self.buffer.start(next_obs[0])
            if self.buffer.added >= max(cfg.learning_starts, 1) and self.buffer.added % cfg.train_freq == 0:
                t1 = time.perf_counter()
                stats.collect_s += t1 - t0
                self._update_round(stats)
                t0 = time.perf_counter()
                stats.update_s += t0 - t1
            obs = next_obs
            if (done and not continuous) or (max_steps is not None and stats.steps >= max_steps):
                break
        stats.collect_s += time.perf_counter() - t0
        return stats

    def _action(self, obs: np.ndarray) -> np.ndarray:
        """The exploring action in [-1, 1] (uniform during a ``uniform`` warm-up)."""
        if self.algo.cfg.warmup == "uniform" and self.buffer.added < self.algo.cfg.learning_starts:
            return (torch.rand((1, self.scaler.low.size)) * 2.0 - 1.0).numpy()
        action = self.algo.act(torch.from_numpy(obs).to(self.device))
        self.algo.check_actions(action)
        return action.cpu().numpy()

    def _update_round(self, stats: EpisodeStats) -> None:
        self.algo.policy.train()
        try:
            for _ in range(self.algo.cfg.gradient_steps):
                for key, value in self.algo.update(self.buffer.sample(self.algo.cfg.batch_size, self.device)).items():
                    stats.diagnostics[key].append(value)
                stats.updates += 1
        finally:
            self.algo.policy.eval()
