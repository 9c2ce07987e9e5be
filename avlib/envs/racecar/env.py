"""``avlib/RacecarLane-v0``: lane following on a closed PyBullet race track, from an on-board camera."""

from __future__ import annotations

import time
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from avlib.envs.episode import ends_episodes
from avlib.envs.racecar.camera import PinholeCamera, look_basis
from avlib.envs.racecar.car import Racecar
from avlib.envs.racecar.config import RacecarEnvConfig
from avlib.envs.racecar.progress import LapCounter
from avlib.envs.racecar.scene_folder import load_track
from avlib.schema import from_data, to_data

DT = 0.01
"""Physics step in seconds (Racecar-Gym's `time_step`); one env step is one physics step."""
STUCK_SPEED = 0.05
START_MODES = ("grid", "grid_jitter", "random")


class RacecarLaneEnv(gymnasium.Env):
    """Drive the MIT racecar around a closed track, keeping to the centre line, from its camera images.

    ## Description
    The paper's Racecar-Gym task, rebuilt on PyBullet: the car of Racecar-Gym (``racecar_differential.urdf`` with
    its actuator constants) on a closed track with walls. Tracks are generated from a seed (``track`` = "austria",
    "oval", "hairpin", "ring"; ``track_seed``) or loaded from a Racecar-Gym scene folder (``track`` = its path).
    Each env owns its physics client, so several envs run in one process or in ``AsyncVectorEnv`` workers.

    ## Action Space
    ``Box(-1, 1, (1,), float32)``: steering; the hinges are position-controlled to ``-a x 0.21`` rad, so ``a > 0``
    turns right (Racecar-Gym's sign). The speed is given: the motor holds ``target_speed`` (Racecar-Gym's `speed`
    actuator). With ``control="steer_motor"`` the space is ``Box(-1, 1, (2,))``, ``[steering, motor]``, the motor
    as in Racecar-Gym: ``a >= 0`` drives towards 100 rad/s with force ``0.5 a``, ``a < 0`` brakes.

    ## Observation Space
    ``Box(0, 255, (image_size, image_size, 3), uint8)``: the RGB image of the camera on Racecar-Gym's camera link
    (lifted ``camera_lift_m``, tilted down ``camera_pitch_deg``, vertical fov ``camera_fov_deg``). The car itself is
    invisible to its own camera. One physics step (0.01 s) and one rendered frame per env step. PyBullet's CPU
    renderer draws everything standing on the floor; the flat floor itself is the ground texture warped by the
    camera's exact floor homography (``ground="homography"``, 2-3x faster), or drawn by PyBullet
    (``ground="pybullet"``); see :mod:`avlib.envs.racecar.camera`.

    ## Rewards
    With ``c = distance_reward`` (default: track length / ``max_episode_steps``, so a whole episode of driving
    forward sums to one track length; the paper's value on its track is 0.11376564), ``ds`` the signed arc-length
    progress of this step along the centre line, ``d`` the lateral offset and ``w`` the lane half-width::
        r = c * [ds > 0] - lane_weight * c * (d / w) ** 2

    Driving backwards earns no distance reward (unlike Racecar-Gym's ``abs(delta)``); on the centre line at
    speed ``r = c``, at the lane edge with the default ``lane_weight = 1``, ``r = 0``. A crash or leaving the track
    gives ``r = 0`` for that step.

    ## Starting State
    ``reset(options={"mode": "grid"})``: on the centre line at the track's start, heading along it, rolling at the
    target speed (the same pose every episode, whatever the seed); a scene folder with a ``starting_grid`` gives
    this pose as its car 0. ``"grid_jitter"`` (the default ``start``): the
    grid pose moved by seeded draws of U[0, 1] m along the line, U[-0.2, 0.2] w sideways and U[-0.1, 0.1] rad of
    heading, so evaluation seeds give different episodes while every start stays on the start line. ``"random"``:
    a uniform point of the track, +-0.3 w lateral, +-0.2 rad heading.
    ``options={"backwards": True}`` turns the car against the driving direction. Progress and laps count from the
    start pose.

    ## Episode Termination
    ``terminated`` with ``info["terminal"]`` = "crash" (any contact with the walls), "off_track" (``|d| > w +
    off_track_m``), "stuck" (slower than 0.05 m/s for ``stuck_s``) or "finished" (``laps`` laps driven);
    ``truncated`` with "time_limit" after ``max_episode_steps``. ``info`` also has ``completion`` (best fraction of
    the ``laps`` driven, 0..1), ``progress`` (signed laps driven since the start), ``lap``, ``lateral_m``,
    ``wall_collision``, ``wrong_way`` (more than 1 m behind the best progress), ``speed_mps``.

    ## Arguments
    ``render_mode`` ("rgb_array": ``render()`` returns a chase-camera frame of ``render_size``), ``config``
    (a :class:`RacecarEnvConfig`) and any of its fields as keyword overrides, e.g.
    ``gymnasium.make("avlib/RacecarLane-v0", track="oval", image_size=64)``.

    ``step_timings`` holds the seconds spent since construction in "physics", "camera" and "reward".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": int(round(1 / DT))}

    def __init__(self, render_mode: str | None = None, config: RacecarEnvConfig | None = None, **overrides: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use 'rgb_array' or None")
        self.cfg: RacecarEnvConfig = from_data(RacecarEnvConfig, {**to_data(config or RacecarEnvConfig()), **overrides},
                                               "RacecarLaneEnv")
        self.render_mode = render_mode
        size = self.cfg.image_size
        self.observation_space = spaces.Box(0, 255, (size, size, 3), np.uint8)
        n_act = 1 if self.cfg.control == "steer" else 2
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), np.float32)
        self.step_timings: dict[str, float] = {"physics": 0.0, "camera": 0.0, "reward": 0.0}
        self._world = _World(self.cfg)
        self.track = self._world.scene.line
        self.distance_reward = self.cfg.distance_reward or self.track.length / self.cfg.max_episode_steps
        self._laps: LapCounter | None = None
        self._steps = 0
        self._stuck_steps = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        options = options or {}
        mode = options.get("mode", self.cfg.start)
        if mode not in START_MODES:
            raise ValueError(f"reset option mode={mode!r} is not supported; use one of {', '.join(START_MODES)}")
        line = self.track
        s0, lateral, dyaw = self._world.scene.grid_start
        if mode == "grid_jitter":
            w = float(line.half_width[line.nearest_index(line.pose_at(s0)[0])])
            s0 += float(self.np_random.uniform(0.0, 1.0))
            lateral += float(self.np_random.uniform(-0.2, 0.2)) * w
            dyaw += float(self.np_random.uniform(-0.1, 0.1))
        elif mode == "random":
            s0 = float(self.np_random.uniform(0.0, line.length))
            w = float(line.half_width[line.nearest_index(line.pose_at(s0)[0])])
            lateral = float(self.np_random.uniform(-0.3, 0.3)) * w
            dyaw = float(self.np_random.uniform(-0.2, 0.2))
        if options.get("backwards", False):
            dyaw += np.pi
        speed = self.cfg.target_speed if self.cfg.control == "steer" else 0.0
        xy = self._world.place_car(s0, lateral, dyaw, speed)
        self._laps = LapCounter(line, xy)
        self._steps = 0
        self._stuck_steps = 0
        obs = self._world.observe()
        return obs, self._info(terminal=None, collision=False, speed=speed)

    @ends_episodes
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        if self._laps is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"action {action!r} must be {self.action_space.shape[0]} finite numbers in [-1, 1]")
        car = self._world.car
        t0 = time.perf_counter()
        car.steer(a[0])
        if self.cfg.control == "steer":
            car.speed_target(self.cfg.target_speed)
        else:
            car.motor(a[1])
        self._world.client.stepSimulation()
        t1 = time.perf_counter()
        obs = self._world.observe()
        t2 = time.perf_counter()
        reward, terminated, truncated, info = self._reward()
        t3 = time.perf_counter()
        self.step_timings["physics"] += t1 - t0
        self.step_timings["camera"] += t2 - t1
        self.step_timings["reward"] += t3 - t2
        return obs, reward, terminated, truncated, info

    def _reward(self) -> tuple[float, bool, bool, dict]:
        """Progress, the reward and the episode end for the state after a physics step."""
        self._steps += 1
        xy, _, speed = self._world.car.pose()
        ds = self._laps.update(xy)
        w = float(self.track.half_width[self._laps.index])
        collision = self._world.car.touches(self._world.scene.walls)
        self._stuck_steps = self._stuck_steps + 1 if abs(speed) < STUCK_SPEED else 0
        terminal = None
        if collision:
            terminal = "crash"
        elif self.cfg.off_track_m is not None and abs(self._laps.lateral) > w + self.cfg.off_track_m:
            terminal = "off_track"
        elif self._laps.best_m >= self.cfg.laps * self.track.length:
            terminal = "finished"
        elif self._stuck_steps * DT >= self.cfg.stuck_s:
            terminal = "stuck"
        elif self._steps >= self.cfg.max_episode_steps:
            terminal = "time_limit"
        c = self.distance_reward
        reward = 0.0
        if terminal not in ("crash", "off_track"):
            reward = c * float(ds > 0.0) - self.cfg.lane_weight * c * (self._laps.lateral / w) ** 2
        truncated = terminal == "time_limit"
        return float(reward), terminal is not None and not truncated, truncated, self._info(terminal, collision, speed)

    def _info(self, terminal: str | None, collision: bool, speed: float) -> dict:
        laps = self._laps
        length = self.track.length
        return {
            "terminal": terminal,
            "completion": float(np.clip(laps.best_m / (self.cfg.laps * length), 0.0, 1.0)),
            "progress": laps.driven_m / length,
            "lap": laps.lap,
            "lateral_m": laps.lateral,
            "wall_collision": collision,
            "wrong_way": laps.wrong_way,
            "speed_mps": float(speed),
        }

    def car_pose(self) -> tuple[np.ndarray, float, float]:
        """The car's position (x, y), yaw and forward speed: what a scripted driver needs."""
        return self._world.car.pose()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._laps is None:
            raise RuntimeError("call reset() before render()")
        return self._world.chase_frame()

    def close(self) -> None:
        if getattr(self, "_world", None) is not None:
            self._world.close()
            self._world = None


class _World:
    """The physics client with one track and one car, and the two cameras that look at it."""

    def __init__(self, cfg: RacecarEnvConfig) -> None:
        from avlib.envs.bullet import direct_client

        self.cfg = cfg
        self.client = direct_client()
        self.client.setTimeStep(DT)
        self.client.setGravity(0.0, 0.0, -9.81)
        self.scene = load_track(self.client, cfg)
        self.homography = cfg.ground == "homography"
        self.camera = PinholeCamera(cfg.image_size, cfg.image_size, cfg.camera_fov_deg, ground=cfg.ground)
        h, w = cfg.render_size
        self.chase = PinholeCamera(w, h, 60.0, ground=cfg.ground)
        self._show_floor(not self.homography)
        self.car = None

    def _show_floor(self, visible: bool) -> None:
        self.client.changeVisualShape(self.scene.floor, -1, rgbaColor=[1.0, 1.0, 1.0, 1.0 if visible else 0.0])

    def place_car(self, s: float, lateral: float, dyaw: float, speed: float) -> np.ndarray:
        """Put the car at arc length ``s`` (+ ``lateral`` m, + ``dyaw`` rad), rolling at ``speed``.

        The car is loaded once; every episode first restores the physics state saved right after loading (joint
        states, contact caches), so an episode does not depend on the episodes before it, and then moves the car.
        """

        xy, heading = self.scene.line.pose_at(s)
        xy = xy + lateral * self.scene.line.normal[self.scene.line.nearest_index(xy)]
        if self.car is None:
            start, start_heading = self.scene.line.pose_at(0.0)
            self.car = Racecar(self.client, float(start[0]), float(start[1]), start_heading)
            self.car.set_visible(False)
            self._fresh = self.client.saveState()
        self.client.restoreState(self._fresh)
        self.car.place(float(xy[0]), float(xy[1]), heading + dyaw, speed)
        return xy

    def observe(self) -> np.ndarray:
        """The on-board camera frame."""

        pos, rot = self.car.camera_pose()
        forward, up = look_basis(rot[:, 0], rot[:, 2], self.cfg.camera_pitch_deg)
        eye = pos + self.cfg.camera_lift_m * rot[:, 2]
        return self.camera.render(self.client, eye, forward, up, self.scene.ground)

    def chase_frame(self) -> np.ndarray:
        """A frame from 0.8 m behind and 0.3 m above the car (Racecar-Gym's follow view), car visible."""
        (x, y), yaw, _ = self.car.pose()
        heading = np.array([np.cos(yaw), np.sin(yaw), 0.0])
        eye = np.array([x, y, 0.35]) - 0.8 * heading
        target = np.array([x, y, 0.1]) + 0.6 * heading
        forward = (target - eye) / np.linalg.norm(target - eye)
        up = np.cross(np.cross(forward, [0.0, 0.0, 1.0]), forward)
        self.car.set_visible(True)
        try:
            return self.chase.render(self.client, eye, forward, up / np.linalg.norm(up), self.scene.ground)
        finally:
            self.car.set_visible(False)

    def close(self) -> None:
        try:
            self.client.disconnect()
        except Exception:  # noqa: BLE001 - a client that already died has nothing left to free
            pass
