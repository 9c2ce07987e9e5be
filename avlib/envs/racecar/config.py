"""Parameters of the Racecar-Gym-style track task (``params.yaml: envs.racecar``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from avlib.schema import bounded


@dataclass
class RacecarEnvConfig:
    """The paper's Racecar-Gym task: lane following on a closed track, A2C x ResNet50."""

    id: str = "avlib/RacecarLane-v0"
    """Gymnasium id of the environment."""
    track: str = "austria"
    """Generated track shape (austria, oval, hairpin, ring), or a path to a Racecar-Gym scene folder."""
    track_seed: int = bounded(0, 0, 2**31 - 1, doc="seed of the generated track's shape (fixed per env)")
    image_size: int = bounded(128, 16, 512, doc="square camera resolution in pixels")
    max_episode_steps: int = bounded(3000, 1, 1_000_000, doc="time limit (truncated); a lap at 2.5 m/s is 1,600-2,700 steps")
    control: Literal["steer", "steer_motor"] = "steer"
    """Actions: steering only at a given speed (the paper's setup), or steering and Racecar-Gym's motor."""
    target_speed: float = bounded(2.5, 0.1, 3.5, doc="given speed in m/s when control is 'steer' (Racecar-Gym's max: 3.5)")
    half_width_m: float = bounded(1.0, 0.4, 3.0, doc="lane half-width of generated tracks, m")
    wall_offset_m: float = bounded(0.4, 0.05, 3.0, doc="verge between lane edge and wall on generated tracks, m")
    off_track_m: float | None = bounded(0.2, 0.0, 10.0, doc="end the episode this far beyond the lane edge (null: never)")
    distance_reward: float | None = bounded(None, 0.0, 100.0, lo_open=True,
                                            doc="reward per forward step; null: track length / max_episode_steps")
    lane_weight: float = bounded(1.0, 0.0, 100.0, doc="lane penalty at the lane edge, in units of the distance reward")
    laps: int = bounded(1, 1, 1000, doc="laps that finish an episode (terminated, terminal 'finished')")
    start: Literal["grid", "grid_jitter", "random"] = "grid_jitter"
    """Start pose: 'grid' = the track's start line on the centre line (the seed changes nothing); 'grid_jitter' =
    the start line with seeded offsets (along <= 1 m, sideways <= 0.2 w, heading <= 0.1 rad), so evaluation seeds
    differ; 'random' = anywhere on the track, with jitter."""
    stuck_s: float = bounded(2.0, 0.1, 1000.0, doc="end the episode after this long below 0.05 m/s")
    camera_fov_deg: float = bounded(90.0, 20.0, 150.0, doc="vertical field of view of the car camera (Racecar-Gym: 90)")
    camera_pitch_deg: float = bounded(10.0, -30.0, 60.0, doc="downward tilt of the car camera")
    camera_lift_m: float = bounded(0.1, 0.0, 1.0, doc="camera height above Racecar-Gym's camera link")
    ground: Literal["homography", "pybullet"] = "homography"
    """How the floor is drawn in camera frames (see avlib/envs/racecar/camera.py); both give the same geometry."""
    render_size: tuple[int, int] = bounded((240, 320), 16, 2048, doc="chase-camera frame size, height x width")
