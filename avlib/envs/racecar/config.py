"""Parameters of the Racecar-Gym-style track task (``params.yaml: envs.racecar``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from avlib.schema import bounded


@dataclass
class RacecarEnvConfig:
    """The paper's Racecar-Gym task: lane following on a closed track, A2C x ResNet50."""

    id: Literal["avlib/RacecarLane-v0"] = "avlib/RacecarLane-v0"
    """Gymnasium id of the environment."""
    track: str = "austria"
    """Generated track shape, or a path to a Racecar-Gym scene folder."""
    image_size: int = bounded(128, 16, 512, doc="square camera resolution in pixels")
    max_episode_steps: int = bounded(2000, 1, 1_000_000, doc="time limit (reported as truncated)")
