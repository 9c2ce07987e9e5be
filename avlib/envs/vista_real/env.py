"""``avlib/VistaRealLaneObstacle-v0``: the paper's VISTA task run on the real VISTA 2.0.6 simulator.

Same task as :class:`avlib.envs.vista.env.VistaLaneObstacleEnv` (observation, action, eq. 3-5 reward,
terminations, info keys, start sampling, options), but dynamics, re-localization, view synthesis (pyrender
over Mesa EGL), the obstacle's placement and rendering (a mesh from :mod:`avlib.envs.vista_real.meshes`)
and the car footprints are VISTA's own: ``vista.tasks.MultiAgentBase`` with two cars, the second static.
Episode starts are drawn from the same candidates as avlib's env (frames with the obstacle's distance of
recorded road ahead), so both envs can be started at the same frame for comparisons.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avlib.envs.episode import ends_episodes
from avlib.envs.vista.dynamics import CarGeometry
from avlib.envs.vista.env import (
    TIMING_KEYS,
    VistaLaneObstacleEnv,
    action_curvature,
    curvature_bound,
    episode_start,
    obstacle_starts,
    pinned_start,
    task_config,
)
from avlib.envs.vista.obstacle import PAINTS
from avlib.envs.vista.regions import Region, finish_observation, observation_region, observation_shape
from avlib.envs.vista.reward import TaskRules
from avlib.envs.vista.routes import SIM_SIZE, find_traces
from avlib.envs.vista_real import task as vtask
from avlib.envs.vista_real.compat import import_vista


class VistaRealLaneObstacleEnv(gym.Env):
    __doc__ = (VistaLaneObstacleEnv.__doc__ or "").replace(
        "Data-driven lane following past a static obstacle car (the paper's VISTA task).",
        "The paper's VISTA task (lane following past a static obstacle car) on the real VISTA 2.0.6 simulator.",
    ) + """
    ## Real VISTA
    Needs the optional extra (``make vista``): ``vista==2.0.6`` with pyrender over headless EGL. The obstacle is
    VISTA's second agent, placed by ``MultiAgentBase``'s rule on its look-ahead road at the distance and lateral
    offset avlib's env draws for the same seed (so a seed gives the same start frame and obstacle place in both),
    and drawn from a generated car mesh pack (``mesh_dir``, default ``data/cache/vista_carpack``, written on first
    use). ``size`` is VISTA's camera ``config['size']`` (default 400x640, the paper's). Every step runs VISTA's
    OpenGL view synthesis of the full frame, so this env is about 1000x slower than avlib's (2 vs 1,700 steps/s on a
    2-core CPU); it exists to check avlib against and to run the task on the simulator the paper names. Differences
    in bookkeeping: ``step_timings["synthesis"]`` includes the obstacle (VISTA renders both in one pass;
    ``"obstacle"`` stays 0), ``info["obstacle_distance_m"]`` is the straight-line centre distance, and
    ``info["start_relative"]`` is VISTA's ego pose in the start pose's frame (lateral right, forward, yaw left).
    """
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, trace_paths: list[str | Path] | None = None, obs: str = "cnn", render_mode: str | None = None,
                 size: tuple[int, int] = SIM_SIZE, mesh_dir: str | Path | None = None, **task: Any) -> None:
        self.config, self._time_limit = task_config(self, obs, render_mode, task)
        self.obs_kind, self.render_mode, self.size = obs, render_mode, (int(size[0]), int(size[1]))
        self.car = CarGeometry()
        self.trace_paths = [Path(p) for p in find_traces(trace_paths)]
        self.routes = [vtask.load_route_paths(p) for p in self.trace_paths]
        if self.config.reward != "paper":
            raise ValueError(f"reward={self.config.reward!r} is not supported on the real VISTA (its footprints are not "
                             "clipped to the road); use reward='paper'")
        self._starts = obstacle_starts(self.routes, self.config, self.car, with_obstacle=True)
        camera = self.routes[0].source_camera.resized(*self.size)
        self._region: Region = observation_region(camera, obs)
        self.rules = TaskRules(self.config, self.car)
        self._max_curvature = curvature_bound(self.config, self.car)
        self.action_space = spaces.Box(-self._max_curvature, self._max_curvature, (1,), np.float32)
        self.observation_space = spaces.Box(0, 255, (*observation_shape(self._region, obs), 3), np.uint8)
        self.step_timings = dict.fromkeys(TIMING_KEYS, 0.0)
        import_vista()
        self.task = vtask.build_task(self.trace_paths, self.routes, self.size, self.config, self.car, mesh_dir)
        self._frame_bgr: np.ndarray | None = None
        self._started = False

    # -- episode -------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode; ``options`` may pin ``trace_index``, ``segment_index`` and ``start_index`` (avlib's)."""
        super().reset(seed=seed)
        r, s, start = episode_start(self._starts, self.config, self.np_random)
        if options:  # same keys and checks as avlib's env
            r, s, start = pinned_start(self.routes, options, r, s, start)
        self._r, self._s, self._start = r, s, start
        self._path = self.routes[r].paths[s]
        obstacle = self._obstacle_placement()
        vista_seed = int(self.np_random.integers(2**31 - 1))
        vtask.reset_task(self.task, r, int(self._path.frames[start]), vista_seed, obstacle)
        self._kappa, self._steps, self._started = 0.0, 0, True
        self._frame_bgr = self.task.ego_agent.observations["camera_front"]
        return self._observe(), self._info(None)

    def _obstacle_placement(self) -> tuple[float, float]:
        """Where the obstacle stands: the draws of avlib's ``VistaLaneEnv._spawn_obstacle`` (same generator, same
        order: distance along the route, lateral offset, paint), so one seed places it alike in both envs, given as
        VISTA's placement takes them (straight-line distance from the start pose). The paint draw only keeps the
        generator in step; VISTA paints its mesh from its own seed."""
        distance = float(self.np_random.uniform(*self.config.obstacle_distance_m))
        lateral = float(self.np_random.uniform(*self.config.obstacle_lateral_m))
        self.np_random.integers(len(PAINTS))
        x0, y0, _ = self._path.pose(self._start)
        x1, y1, _ = self._path.pose_at_arc(float(self._path.arc[self._start] + distance))
        return math.hypot(x1 - x0, y1 - y0), lateral

    @ends_episodes
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Steer by curvature for ``1/30`` s in VISTA; see the class docstring for rewards and termination."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        kappa = action_curvature(action, self._max_curvature)  # same validation and clipping as avlib's env
        clock = time.perf_counter
        t0 = clock()
        self._kappa = kappa
        vtask.step_dynamics(self.task, kappa, self.car.dt)
        self._steps += 1
        t1 = clock()
        vtask.capture(self.task)
        self._frame_bgr = self.task.ego_agent.observations["camera_front"]
        obs = self._observe()
        t2 = clock()
        terminal, reward = vtask.outcome(self.task, kappa, self.rules)
        t3 = clock()
        self.step_timings["dynamics"] += t1 - t0
        self.step_timings["synthesis"] += t2 - t1  # VISTA renders background and obstacle in one call
        self.step_timings["reward"] += t3 - t2
        truncated = terminal is None and self._time_limit is not None and self._steps >= self._time_limit
        return obs, reward, terminal is not None, truncated, self._info(terminal)

    # -- views ---------------------------------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        return finish_observation(crop_region(self._frame_bgr[..., ::-1], self._region), self.obs_kind)

    def render(self) -> np.ndarray | None:
        """VISTA's full synthesized frame (RGB) with the obstacle (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self._frame_bgr is None:
            return None
        return np.ascontiguousarray(self._frame_bgr[..., ::-1])

    def _info(self, terminal: str | None) -> dict:
        ego, path = self.task.ego_agent, self._path
        lat, lon, yaw = (float(v) for v in ego.relative_state.numpy())
        index = int(np.clip(np.searchsorted(path.frames, ego.frame_number), 0, len(path) - 1))
        route_len = float(path.arc[-1] - path.arc[self._start])
        progress = float(path.arc[index] + lon - path.arc[self._start])
        pose = ego.ego_dynamics.numpy()
        info = {"terminal": terminal, "completion": min(max(progress / route_len, 0.0), 1.0),
                "distance_m": max(progress, 0.0), "lateral_m": lat, "longitudinal_m": lon, "yaw_rad": yaw,
                "steering_deg": self.car.steering_wheel_deg(self._kappa), "speed_mps": float(ego.human_speed),
                "frame": int(ego.frame_number), "trace": self.routes[self._r].name,
                # VISTA's ego pose in the frame of the start pose: (lateral right, forward, yaw left).
                "start_relative": (float(pose[0]), float(pose[1]), float(pose[2]))}
        ado = self.task.world.agents[1].ego_dynamics.numpy()
        info["obstacle_distance_m"] = float(math.hypot(ado[0] - pose[0], ado[1] - pose[1]))
        return info

    def close(self) -> None:
        """Close VISTA's video streams and OpenGL renderer."""
        if getattr(self, "task", None) is not None:
            vtask.close_task(self.task)
            self.task = None


def crop_region(frame_rgb: np.ndarray, region: Region) -> np.ndarray:
    """``region`` of a full frame: a plain crop, or crop then bilinear resize when the region is scaled (ViT)."""
    x0, y0 = int(round(region.x0)), int(round(region.y0))
    side_h, side_w = int(round(region.height * region.scale)), int(round(region.width * region.scale))
    window = frame_rgb[y0:y0 + side_h, x0:x0 + side_w]
    if region.scale == 1.0:
        return np.ascontiguousarray(window)
    import cv2

    return cv2.resize(np.ascontiguousarray(window), (region.width, region.height), interpolation=cv2.INTER_LINEAR)
