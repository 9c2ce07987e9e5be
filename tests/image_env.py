"""A tiny, fast image environment for the trainer tests and the training-speed benchmark.

A car drifts sideways on a straight road; the observation is a camera-like uint8 HWC image with the lane
band where the road centre appears, the action (Box(1,) in [-1, 1]) steers back, the reward is the
paper's lane term ``1 - (q_lat / Z_lat)^2``. Leaving the lane terminates (``info["terminal"]``); the
time limit truncates. ``info["completion"]`` is the fraction of the time limit driven, as the real
envs report track completion.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np

ENV_ID = "image_env:avlib-test/Image-v0"
"""Makeable from any process with ``tests/`` on ``sys.path`` (gymnasium imports the module first)."""


class ImageEnv(gymnasium.Env):
    """Lane keeping from pixels at any image size (e.g. 64x64 for the CNN, 32x32 for the tiny ViT/ResNet).

    Args:
        height, width: observation size.
        max_steps: time limit (reported as ``truncated``).
        drift: standard deviation of the per-step lateral disturbance.
        can_fail: whether leaving the lane terminates the episode (off: every episode runs to the limit).
        nan_reward_at: emit NaN rewards from this step on, counted over the instance's lifetime (to test
            divergence handling); ``None`` never.
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, height: int = 32, width: int = 32, max_steps: int = 20, drift: float = 0.08,
                 can_fail: bool = True, nan_reward_at: int | None = None, render_mode: str | None = None) -> None:
        self.height, self.width, self.max_steps = height, width, max_steps
        self.drift, self.can_fail, self.nan_reward_at = drift, can_fail, nan_reward_at
        self.render_mode = render_mode
        self.observation_space = gymnasium.spaces.Box(0, 255, (height, width, 3), np.uint8)
        self.action_space = gymnasium.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._cols = np.arange(width)
        self.x, self.t, self.lifetime_steps = 0.0, 0, 0

    def _obs(self) -> np.ndarray:
        centre = self.width / 2 - self.x * self.width / 4
        band = (np.abs(self._cols - centre) < max(1, self.width // 16)).astype(np.uint8) * 255
        img = np.empty((self.height, self.width, 3), np.uint8)
        img[..., 0] = band
        img[..., 1] = band // 2
        img[..., 2] = np.linspace(40, 200, self.height, dtype=np.uint8)[:, None]
        return img

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-0.3, 0.3)), 0
        return self._obs(), {"terminal": None, "completion": 0.0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        self.x += 0.1 * float(np.clip(action[0], -1, 1)) + float(self.np_random.normal(0, self.drift))
        self.t += 1
        self.lifetime_steps += 1
        out = self.can_fail and abs(self.x) > 1.0
        reward = 0.0 if out else 1.0 - self.x**2
        if self.nan_reward_at is not None and self.lifetime_steps >= self.nan_reward_at:
            reward = float("nan")
        truncated = not out and self.t >= self.max_steps
        info = {"terminal": "out_of_lane" if out else None, "completion": self.t / self.max_steps}
        return self._obs(), reward, out, truncated, info

    def render(self) -> np.ndarray:
        return self._obs()


if "avlib-test/Image-v0" not in gymnasium.registry:
    gymnasium.register("avlib-test/Image-v0", entry_point=ImageEnv)
