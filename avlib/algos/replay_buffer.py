"""Replay memory for image observations: every frame stored once, as uint8.

A transition's next observation is the frame stored right after its own, so the buffer keeps one frame per step
(plus one per episode: the reset frame) instead of two observations per transition. Frames and transitions live in
rings of the same capacity; the frames ring turns a little faster (one reset frame per episode), and a transition
whose frame has been overwritten is no longer sampled (:attr:`ReplayBuffer.oldest`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch


@dataclass
class ReplayBatch:
    """``batch_size`` transitions sampled uniformly, on the training device."""

    obs: torch.Tensor
    """``(B, H, W, C)`` uint8 observations."""
    actions: torch.Tensor
    """``(B, A)`` actions taken (normalized space, [-1, 1])."""
    rewards: torch.Tensor
    """``(B,)`` rewards."""
    next_obs: torch.Tensor
    """``(B, H, W, C)`` uint8 observations after the action (the final one where an episode ended)."""
    terminated: torch.Tensor
    """``(B,)`` 1.0 where the task ended (no bootstrap); a truncation bootstraps from ``next_obs``."""

    def __len__(self) -> int:
        return int(self.obs.shape[0])


def memory_bytes(capacity: int, obs_shape: tuple[int, ...], action_dim: int) -> int:
    """What a buffer of ``capacity`` transitions of these observations occupies once full."""
    per_transition = action_dim * 4 + 4 + 1 + 8  # action, reward, terminated, frame counter
    return capacity * (int(np.prod(obs_shape)) + per_transition)


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation (Linux ``MemAvailable``), ``None`` where unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


class ReplayBuffer:
    """Transitions of one worker, uniform sampling with the global torch generator (seeded, checkpointed).

    Use: :meth:`start` with an episode's first observation, then :meth:`add` per step with the observation that
    followed (the final observation when the episode ended there).
    """

    def __init__(self, capacity: int, obs_shape: tuple[int, ...], action_dim: int) -> None:
        self.capacity = capacity
        self.obs_shape = tuple(obs_shape)
        # torch.zeros maps untouched pages lazily: a large buffer costs memory only as it fills.
        self.frames = torch.zeros((capacity, *self.obs_shape), dtype=torch.uint8)
        self.actions = torch.zeros((capacity, action_dim), dtype=torch.float32)
        self.rewards = torch.zeros(capacity, dtype=torch.float32)
        self.terminated = torch.zeros(capacity, dtype=torch.bool)
        self.obs_frame = torch.zeros(capacity, dtype=torch.int64)
        """Per transition: the absolute number of its observation's frame (the next one is that plus one)."""
        self.frames_added = 0
        self.added = 0
        """Transitions stored so far (absolute; slot ``added % capacity`` is next)."""
        self.oldest = 0
        """The oldest transition still sampled (absolute)."""

    def __len__(self) -> int:
        """Transitions that can be sampled."""
        return self.added - self.oldest

    def _push_frame(self, obs: np.ndarray) -> int:
        number = self.frames_added
        self.frames[number % self.capacity] = torch.from_numpy(np.ascontiguousarray(obs))
        self.frames_added += 1
        lost = self.frames_added - self.capacity  # frames numbered below this are gone
        while self.oldest < self.added and int(self.obs_frame[self.oldest % self.capacity]) < lost:
            self.oldest += 1
        return number

    def start(self, obs: np.ndarray) -> None:
        """An episode begins with observation ``obs``."""
        self._current = self._push_frame(obs)

    def add(self, action: np.ndarray, reward: float, terminated: bool, next_obs: np.ndarray) -> None:
        """The step from the current observation by ``action`` to ``next_obs``."""
        slot = self.added % self.capacity
        self.obs_frame[slot] = self._current
        self.actions[slot] = torch.from_numpy(np.asarray(action, np.float32))
        self.rewards[slot] = float(reward)
        self.terminated[slot] = bool(terminated)
        self.added += 1
        self.oldest = max(self.oldest, self.added - self.capacity)
        self._current = self._push_frame(next_obs)

    def sample(self, batch_size: int, device: torch.device) -> ReplayBatch:
        """``batch_size`` transitions drawn uniformly (with replacement) from the sampleable ones."""
        if not len(self):
            raise ValueError("the replay buffer is empty; add transitions before sampling")
        slots = (self.oldest + torch.randint(0, len(self), (batch_size,))) % self.capacity
        frame = self.obs_frame[slots]
        return ReplayBatch(obs=self.frames[frame % self.capacity].to(device),
                           actions=self.actions[slots].to(device), rewards=self.rewards[slots].to(device),
                           next_obs=self.frames[(frame + 1) % self.capacity].to(device),
                           terminated=self.terminated[slots].float().to(device))

    def state_dict(self) -> dict[str, torch.Tensor | int]:
        """The filled part of the rings and the counters (for a checkpoint; a resumed run samples identically)."""
        frames, steps = min(self.frames_added, self.capacity), min(self.added, self.capacity)
        return {"frames": self.frames[:frames].clone(), "actions": self.actions[:steps].clone(),
                "rewards": self.rewards[:steps].clone(), "terminated": self.terminated[:steps].clone(),
                "obs_frame": self.obs_frame[:steps].clone(), "frames_added": self.frames_added, "added": self.added,
                "oldest": self.oldest, "current": getattr(self, "_current", -1)}

    def load_state_dict(self, state: dict[str, torch.Tensor | int]) -> None:
        """Restore what :meth:`state_dict` returned.

        Raises:
            ValueError: the state does not fit this buffer's capacity, frame shape or action size.
        """
        try:
            counters = {k: int(state[k]) for k in ("frames_added", "added", "oldest", "current")}
            arrays = {k: state[k] for k in ("frames", "actions", "rewards", "terminated", "obs_frame")}
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"its replay buffer is incomplete ({exc})") from None
        frames, steps = min(counters["frames_added"], self.capacity), min(counters["added"], self.capacity)
        expected = {"frames": (frames, *self.obs_shape), "actions": (steps, self.actions.shape[1]), "rewards": (steps,),
                    "terminated": (steps,), "obs_frame": (steps,)}
        for key, shape in expected.items():
            value = arrays[key]
            if not isinstance(value, torch.Tensor) or tuple(value.shape) != shape:
                raise ValueError(f"its replay buffer's {key} does not fit a buffer of {self.capacity} transitions of "
                                 f"{'x'.join(map(str, self.obs_shape))} frames")
        self.frames[:frames] = arrays["frames"]
        for key in ("actions", "rewards", "terminated", "obs_frame"):
            getattr(self, key)[:steps] = arrays[key]
        self.frames_added, self.added, self.oldest = counters["frames_added"], counters["added"], counters["oldest"]
        self._current = counters["current"]
