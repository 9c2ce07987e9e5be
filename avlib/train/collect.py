"""Lines 4-16 of Algorithm 1 for the on-policy family: collect one training episode with the current policy,
updating it from the rollout as the algorithm asks."""

from __future__ import annotations

import copy
import time
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
import torch

from avlib.algos.buffer import RolloutBuffer
from avlib.algos.on_policy import OnPolicyAlgorithm
from avlib.seeding import train_seeds
from avlib.train.envs import ActionScaler
from avlib.train.evaluate import episode_result


@dataclass
class EpisodeStats:
    """What one protocol training episode reports."""

    returns: list[float] = field(default_factory=list)
    """Returns of every worker episode that finished."""
    finished: list[dict] = field(default_factory=list)
    """What each of those episodes reports, in the same order (:func:`~avlib.train.evaluate.episode_result`: its
    return, steps, completion, distance and terminal cause)."""
    steps: int = 0
    """Environment steps over all workers."""
    updates: int = 0
    collect_s: float = 0.0
    update_s: float = 0.0
    diagnostics: dict[str, list[float]] = field(default_factory=lambda: defaultdict(list))


class RolloutCollector:
    """Steps the training workers with batched inference and calls the algorithm's update on the rollout.

    A protocol episode lasts until every worker has finished one episode; a worker that finishes early is
    reset (same step) and keeps collecting, and the episodes still running at the end are cut and treated as
    truncated (bootstrapped). An algorithm that carries rollouts (``episode_end: carry``) updates only every
    ``n_steps``; what is left at an episode's end stays in :attr:`buffer` for the next one (and the checkpoint).
    The policy acts in eval mode and learns in train mode, which matters only for
    ResNet50's BatchNorm (running statistics while acting, batch statistics in the update). Every episode
    starts from ``reset(seed=...)`` with seeds from :func:`avlib.seeding.train_seeds`, so a checkpoint at an
    episode boundary needs no simulator state.
    """

    def __init__(self, envs: object, algo: OnPolicyAlgorithm, seed: int, device: torch.device) -> None:
        self.envs, self.algo, self.seed, self.device = envs, algo, seed, device
        self.scaler = ActionScaler(envs.single_action_space)
        self.buffer = RolloutBuffer()
        self._stream: tuple[np.ndarray, _Running] | None = None
        """Where :meth:`run_update` left the workers (their observations and running episodes)."""
        self._stream_log: _StreamLog | None = None
        """How :meth:`run_update`'s workers got where they are: the update their stream began at and every action
        they were sent since, which a resume replays (the checkpoint's ``stream``)."""

    def state_dict(self) -> dict[str, dict[str, torch.Tensor]]:
        """The checkpoint's share: the rollout carried into the next protocol episode (empty when none is) and, for
        rows of updates, the workers' stream (:meth:`run_update`)."""
        state = {"rollout": self.buffer.state_dict()}
        if self._stream_log is not None:
            state["stream"] = self._stream_log.state_dict()
        return state

    def load_state_dict(self, state: dict[str, object]) -> None:
        """Restore what :meth:`state_dict` returned (a checkpoint without a rollout carries none).

        Raises:
            ValueError: the checkpoint's ``stream`` does not fit these workers (one line).
        """
        self.buffer.load_state_dict(state.get("rollout", {}), self.device)
        if "stream" in state:
            self._stream_log = _StreamLog.from_state(state["stream"], self.envs.num_envs,
                                                     self.envs.single_action_space.shape)

    def snapshot(self) -> dict[str, dict[str, torch.Tensor]]:
        """The state at this episode boundary, safe from the collection that goes on (a copy: rollouts are small)."""
        return copy.deepcopy(self.state_dict())

    def snapshot_state(self, snapshot: dict[str, dict[str, torch.Tensor]]) -> dict[str, dict[str, torch.Tensor]]:
        """The checkpoint keys of a :meth:`snapshot`."""
        return snapshot

    def run_episode(self, episode: int, max_steps: int | None = None, continuous: bool = False) -> EpisodeStats:
        """Collect protocol episode ``episode`` (0-based) and update along the way.

        Args:
            episode: protocol episode index (fixes the workers' reset seeds).
            max_steps: stop after this many environment steps (benchmarks); the protocol passes none.
            continuous: keep going through episode ends until ``max_steps``, updating only every ``n_steps``
                (the schedule of SB3's ``learn``, for like-for-like throughput); the protocol passes False.
        """
        if continuous and max_steps is None:
            raise ValueError("continuous collection needs max_steps")
        n = self.envs.num_envs
        stats = EpisodeStats()
        self.algo.policy.eval()  # BatchNorm (ResNet50) acts with running statistics, also at batch size 1
        obs, _ = self.envs.reset(seed=train_seeds(self.seed, episode, n))
        finished_once = np.zeros(n, dtype=bool)
        running = _Running(n)
        t0 = time.perf_counter()
        carry = self.algo.carries_rollouts and not continuous
        while True:
            obs, done = self._advance(obs, running, stats)
            finished_once |= done
            end = (not continuous and finished_once.all()) or (max_steps is not None and stats.steps >= max_steps)
            if (end and not carry) or (self.algo.n_steps is not None and len(self.buffer) >= self.algo.n_steps):
                t0 = self._timed_update(obs, stats, t0)
            if end:
                if carry and len(self.buffer):
                    self._cut_running(obs, ~done)
                break
        return stats

    def run_update(self, index: int) -> EpisodeStats:
        """``n_steps`` vector steps, then one update (``protocol.rows: authors`` for an algorithm whose rows are
        updates: A2C). The workers' episodes run on across calls, each worker reset as its episode ends; the first
        call resets them all with the training seeds of ``index``. After a resume the first call rebuilds the
        workers' mid-episode state by replaying, from that reset, every action they were sent (the checkpoint's
        ``stream``; environment steps only, no network), so a resumed run continues as if never stopped; a
        checkpoint without one (written before streams were kept) restarts the workers' episodes at ``index``."""
        if self._stream is None:
            if self._stream_log is None:
                self._stream_log = _StreamLog(index, [])
            obs, _ = self.envs.reset(seed=train_seeds(self.seed, self._stream_log.origin, self.envs.num_envs))
            running = _Running(self.envs.num_envs)
            for action in self._stream_log.actions:
                obs, rewards, terminated, truncated, _ = self.envs.step(action)
                running.count(np.asarray(rewards, np.float64))
                running.restart(terminated | truncated)
            self._stream = (obs, running)
        obs, running = self._stream
        stats = EpisodeStats()
        self.algo.policy.eval()
        t0 = time.perf_counter()
        for _ in range(self.algo.n_steps):
            obs, _ = self._advance(obs, running, stats, log=self._stream_log.actions)
        self._timed_update(obs, stats, t0)
        self._stream = (obs, running)
        return stats

    def _advance(self, obs: np.ndarray, running: _Running, stats: EpisodeStats,
                 log: list[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One vector step; the episodes it finishes go into ``stats``, and the action the workers were sent into
        ``log`` when one is given. Returns the next observations and which workers' episodes ended."""
        obs, done, rewards, terminated, info = self._step(obs, log)
        running.count(rewards)
        final = info.get("final_info", {})
        for i in np.flatnonzero(done):
            stats.returns.append(float(running.returns[i]))
            stats.finished.append(episode_result(float(running.returns[i]), int(running.steps[i]), bool(terminated[i]),
                                                 not terminated[i], worker_info(final, i)))
        running.restart(done)
        stats.steps += self.envs.num_envs
        return obs, done

    def _timed_update(self, obs: np.ndarray, stats: EpisodeStats, t0: float) -> float:
        """Update on the buffered rollout, timing collection (since ``t0``) and the update; returns the time now."""
        t1 = time.perf_counter()
        stats.collect_s += t1 - t0
        for key, value in self._update(obs).items():
            stats.diagnostics[key].append(value)
        stats.updates += 1
        t2 = time.perf_counter()
        stats.update_s += t2 - t1
        return t2

    def _cut_running(self, obs: np.ndarray, running: np.ndarray) -> None:
        """Close the carried rollout at a protocol episode's end: still-running workers are truncated there."""
        if not running.any():
            return
        values = self._values(obs) if self.algo.uses_critic else np.zeros(len(running))
        self.buffer.cut(running, values)

    def _step(self, obs: np.ndarray, log: list[np.ndarray] | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        obs_t = torch.from_numpy(obs).to(self.device)
        action, logp, value = self.algo.act(obs_t)
        self.algo.check_actions(action)
        env_action = self.scaler(action.cpu().numpy())
        if log is not None:
            log.append(env_action)
        next_obs, rewards, terminated, truncated, info = self.envs.step(env_action)
        final_values = np.zeros(len(rewards))
        cut = truncated & ~terminated
        if cut.any() and self.algo.uses_critic:
            # Bootstrap a time-limit cut from the true final state, not from the reset observation.
            idx = np.flatnonzero(cut)
            final = np.stack([info["final_obs"][i] for i in idx])
            final_values[idx] = self._values(final)
        self.buffer.add(obs_t, action, logp, value.cpu().numpy(), np.asarray(rewards, np.float64), terminated,
                        truncated, final_values)
        return next_obs, terminated | truncated, np.asarray(rewards, np.float64), terminated, info

    def _values(self, obs: np.ndarray) -> np.ndarray:
        return self.algo.values(torch.from_numpy(np.ascontiguousarray(obs)).to(self.device)).cpu().numpy()

    def _update(self, obs: np.ndarray) -> dict[str, float]:
        # Rows that did not end bootstrap from the state the rollout stopped in (a protocol-episode cut too).
        last = self._values(obs) if self.algo.uses_critic else np.zeros(self.envs.num_envs)
        advantages, returns = self.algo.targets(self.buffer, last)
        batch = self.buffer.batch(advantages, returns, self.device, last_obs=torch.from_numpy(np.ascontiguousarray(obs)))
        self.buffer.clear()
        self.algo.policy.train()
        try:
            return self.algo.update(batch)
        finally:
            self.algo.policy.eval()


class _Running:
    """The return and length so far of each worker's current episode."""

    def __init__(self, n: int) -> None:
        self.returns = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)

    def count(self, rewards: np.ndarray) -> None:
        """Add one vector step and its rewards."""
        self.returns += rewards
        self.steps += 1

    def restart(self, done: np.ndarray) -> None:
        """The workers whose episodes ended (``done``) start their next from zero."""
        self.returns[done], self.steps[done] = 0.0, 0


@dataclass
class _StreamLog:
    """The workers' stream of :meth:`RolloutCollector.run_update`: the update whose training seeds reset them, and
    the environment action of every vector step since (a resume replays them)."""

    origin: int
    actions: list[np.ndarray]

    def state_dict(self) -> dict[str, torch.Tensor]:
        stacked = np.stack(self.actions) if self.actions else np.zeros(0, np.float32)
        return {"origin": torch.tensor(self.origin, dtype=torch.int64), "actions": torch.from_numpy(stacked)}

    @classmethod
    def from_state(cls, state: object, num_envs: int, action_shape: tuple[int, ...]) -> _StreamLog:
        """The log a checkpoint holds, checked against the workers it is to drive.

        Raises:
            ValueError: a missing key or an action array of the wrong shape (one line).
        """
        if not isinstance(state, dict) or not {"origin", "actions"} <= state.keys():
            raise ValueError("its stream lacks origin or actions")
        actions = state["actions"]
        if not isinstance(actions, torch.Tensor) or (actions.numel() and tuple(actions.shape[1:]) !=
                                                      (num_envs, *action_shape)):
            shape = tuple(actions.shape) if isinstance(actions, torch.Tensor) else type(actions).__name__
            raise ValueError(f"its stream's actions {shape} do not fit {num_envs} workers of action shape "
                             f"{action_shape}")
        return cls(int(state["origin"]), list(actions.cpu().numpy()))


def worker_info(batched: dict, i: int) -> dict:
    """Worker ``i``'s entries of a vector env's batched ``info`` (a key is present where its ``_key`` mask is set)."""
    return {k: v[i] for k, v in batched.items() if not k.startswith("_") and batched.get(f"_{k}", np.ones(i + 1))[i]}
