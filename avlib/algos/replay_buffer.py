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
        # numpy's zeros come from calloc, whose untouched pages the kernel maps lazily, so a large buffer costs
        # memory only as it fills (torch.zeros writes every byte at once).
        self.frames = torch.from_numpy(np.zeros((capacity, *self.obs_shape), dtype=np.uint8))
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
        self._current = -1
        self._mark: dict[str, int] | None = None
        self._undo_frames: dict[int, torch.Tensor] = {}
        self._undo_steps: dict[int, tuple[torch.Tensor, ...]] = {}

    def __len__(self) -> int:
        """Transitions that can be sampled."""
        return self.added - self.oldest

    def _push_frame(self, obs: np.ndarray) -> int:
        number = self.frames_added
        slot = number % self.capacity
        if self._mark and number >= self.capacity and number - self.capacity < self._mark["frames_added"]:
            self._undo_frames.setdefault(slot, self.frames[slot].clone())
        self.frames[slot] = torch.from_numpy(np.ascontiguousarray(obs))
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
        if self._mark and self.added >= self.capacity and self.added - self.capacity < self._mark["added"]:
            self._undo_steps.setdefault(slot, tuple(t[slot].clone() for t in self._step_arrays()))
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

    def _step_arrays(self) -> tuple[torch.Tensor, ...]:
        return self.actions, self.rewards, self.terminated, self.obs_frame

    def mark(self) -> int:
        """Remember this moment (an episode boundary): :meth:`state_dict` can give the state as it was here later.

        What the steps after it overwrite is kept aside (at most the frames and transitions of the steps since), so
        a mark costs nothing like a copy of the buffer. Returns the mark's number; a new mark replaces the old one.
        """
        number = (self._mark["number"] + 1) if self._mark else 1
        self._mark = {"number": number, "frames_added": self.frames_added, "added": self.added, "oldest": self.oldest,
                      "current": self._current}
        self._undo_frames, self._undo_steps = {}, {}
        return number

    def state_dict(self, at_mark: int | None = None) -> dict[str, torch.Tensor | int]:
        """The filled part of the rings and the counters (for a checkpoint; a resumed run samples identically).

        Args:
            at_mark: the state as it was at this :meth:`mark` (it must be the latest), instead of now.
        """
        counters = {"frames_added": self.frames_added, "added": self.added, "oldest": self.oldest,
                    "current": self._current}
        if at_mark is not None:
            if not self._mark or self._mark["number"] != at_mark:
                raise ValueError(f"replay buffer: mark {at_mark} is not the latest one")
            counters = {k: self._mark[k] for k in counters}
        frames, steps = min(counters["frames_added"], self.capacity), min(counters["added"], self.capacity)
        state: dict[str, torch.Tensor | int] = {"frames": self.frames[:frames].clone()}
        for key, array in zip(("actions", "rewards", "terminated", "obs_frame"), self._step_arrays(), strict=True):
            state[key] = array[:steps].clone()
        if at_mark is not None:
            for slot, frame in self._undo_frames.items():
                state["frames"][slot] = frame
            for slot, values in self._undo_steps.items():
                for key, value in zip(("actions", "rewards", "terminated", "obs_frame"), values, strict=True):
                    state[key][slot] = value
        return {**state, **counters}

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
