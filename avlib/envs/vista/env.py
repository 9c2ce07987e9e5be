"""The paper's VISTA-style tasks: lane following, with or without a static obstacle car.

Everything the simulator knows comes from recorded traces (frames, times, speed, yaw rate, calibration); the
ego's view is synthesized from the closest recorded frame (:mod:`avlib.envs.vista.synthesis`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from avlib.envs.episode import ends_episodes
from avlib.envs.vista.config import VistaDriving, VistaEnvConfig
from avlib.envs.vista.dynamics import CarGeometry, Localization, RecordedPath, arc_step, compose
from avlib.envs.vista.obstacle import PAINTS, ObstacleCar
from avlib.envs.vista.regions import (
    OBSERVATIONS,
    Region,
    finish_observation,
    full_region,
    observation_region,
    observation_shape,
)
from avlib.envs.vista.reward import EgoCollider, StepState, TaskRules, on_road_part, road_patch
from avlib.envs.vista.routes import Route, StartSampler, find_traces, load_route
from avlib.envs.vista.synthesis import CameraModel, synthesize
from avlib.schema import ParamsError, from_data

OBS_KINDS = OBSERVATIONS


def task_config(env: gym.Env, obs: str, render_mode: str | None, task: dict[str, Any],
                config_class: type[VistaDriving] = VistaEnvConfig) -> tuple[Any, int | None]:
    """Validate an environment's constructor arguments: the task settings (a ``config_class``) and the env's own
    time limit.

    ``gymnasium.make`` consumes ``max_episode_steps`` for its TimeLimit wrapper; the env applies it itself only
    when given directly, so a limit set through ``make`` is never cut short by the default here.
    """

    if obs not in OBS_KINDS:
        raise ValueError(f"obs={obs!r} is not supported; choose one of {', '.join(OBS_KINDS)}")
    if render_mode not in (None, *env.metadata["render_modes"]):
        raise ValueError(f"render_mode={render_mode!r} is not supported; use None or 'rgb_array'")
    if "id" in task:
        raise ParamsError("id: not an environment argument (it picks the environment in gymnasium.make)")
    config = from_data(config_class, task, type(env).__name__)
    return config, config.max_episode_steps if "max_episode_steps" in task else None


TIMING_KEYS = ("dynamics", "synthesis", "obstacle", "reward")


_DOC = """{title}

    ## Description
    The ego car starts on the recorded (human) path, in the middle of the lane, and steers by curvature while
    its speed follows the recording. Each step it is re-localized against the closest recorded frame (VISTA's
    forward search), and its camera view is synthesized from that frame with VISTA's FIXED_PLANE model: a
    ground-plane homography below the horizon, a rotation-only one above it, black where the recording saw
    nothing. The lateral offset from the recorded path is the distance from the lane centre.

    ## Action Space
    ``Box(-0.3354, 0.3354, (1,), float32)``: curvature in 1/m, positive turns left. The bound is what VISTA's
    controller realizes (tire angle ``arctan(2.78 * kappa)`` within its ``steering_bound`` of 0.75 rad).
    Larger values are clipped; a NaN or infinite action raises ``ValueError``.

    ## Observation Space
    ``obs="cnn"``: ``Box(0, 255, (70, 310, 3), uint8)``, RGB, VISTA's region of interest (90x310 at 400x640)
    trimmed by 10 rows top and bottom, the paper's CNN input. ``obs="vit"``: ``(144, 144, 3)``, a square as wide
    as the ROI and centred on it (310x310 at 400x640, so it also shows the horizon), synthesized directly at
    144x144. ``obs="crop_resized"``: ``(144, 144, 3)``, the 70x310 crop resized without keeping its aspect (the
    authors' ViT input). Only these pixels are computed; normalization to [0, 1] belongs to the model.

    ## Rewards
    Paper eq. 3-5: ``r = r_lane + r_collision``, ``r_lane = 1 - (q_lat / Z_lat)^2`` with ``q_lat`` the lateral
    offset and ``Z_lat = road_width / 2``; ``r_collision = -collision_scale * |Buffer(P_ego, collision_buffer_m)
    ∩ P_obstacle| / |P_ego|`` (the paper's "dilated 10-fold", read as the authors' scripts do: a 5 m buffer and a
    factor 10{no_obstacle}); ``collision_denominator="buffered"`` divides by ``|Buffer(P_ego)|`` instead and
    ``reward_floor`` raises each step's reward to at least its value, as the authors' scripts. The maximum is 1.0 per
    step; a terminating step gives 0.

    ## Starting State
{obstacle}    A trace (probability ~ frames), a good segment (~ length) and a frame (VISTA's default: favouring rare
    curvatures) are drawn with ``self.np_random``, among frames with enough recorded road ahead; the ego takes
    the recorded pose there (lateral offset 0, yaw 0). With ``start_seed`` set, every episode starts at that
    seed's draw (the authors' ``world.set_seed(47)`` before every reset); the rest still follows the reset seed.

    ## Episode Termination
    ``terminated`` with ``info["terminal"]`` set to ``"crash"`` (footprint overlap with the obstacle above 5 % of
    the ego's area, VISTA's threshold), ``"out_of_lane"`` (``|lateral| > road_width / 2``), ``"max_rotation"``
    (steering-wheel angle ``degrees(arctan(2.78 * kappa)) * 14.7`` beyond ``max_rotation_deg``; 130 degrees is
    ``|kappa| > 0.0559`` 1/m) or ``"route_end"`` (the closest recorded frame is the segment's last), checked in
    that order (``max_rotation`` by ``rotation_limit="heading"``: ``|yaw|`` from the closest recorded pose beyond
    ``max_heading_deg``, VISTA's default terminal condition). ``truncated`` after ``max_episode_steps`` steps (1000
    as registered; ``gymnasium.make(..., max_episode_steps=N)`` or the constructor argument changes it; no cap with
    ``max_episode_steps=-1`` in ``gymnasium.make``, or ``max_episode_steps: null`` in the task settings through
    :func:`avlib.train.envs.make_env`).

    ``info`` holds ``terminal`` (None or the cause), ``completion`` (0..1 of the route from the start frame to
    the segment's end), ``distance_m`` (progress along it), ``lateral_m``, ``longitudinal_m``, ``yaw_rad``
    (ego relative to the closest recorded pose), ``steering_deg``, ``speed_mps``, ``frame``, ``trace`` and, with
    an obstacle, ``obstacle_distance_m`` (along the route, ego centre to obstacle centre).

    ## Arguments
    ``gymnasium.make("avlib/VistaLane-v0", trace_paths=None, obs="cnn", render_mode=None, **task)``:
    ``trace_paths`` the trace folders (default: every trace under ``data/traces/``; run ``dvc repro trace_prep``
    to record them); ``render_mode="rgb_array"`` for the full 400x640 synthesized frame; ``task`` any field of
    :class:`avlib.envs.vista.config.VistaEnvConfig` (``road_width``, ``obstacle_distance_m``,
    ``obstacle_lateral_m``, ``collision_buffer_m``, ``collision_scale``, ``max_rotation_deg``,
    ``max_episode_steps``), validated with its ranges. ``self.step_timings`` accumulates seconds per phase
    (dynamics, synthesis, obstacle, reward) since construction.
    """

_OBSTACLE_TEXT = (
    "    A car-shaped obstacle (body, cabin, wheels; VISTA's paint colours moved halfway toward the background\n"
    "    mean, Lambertian shading) stands U[obstacle_distance_m] m ahead on the recorded road, shifted\n"
    "    U[obstacle_lateral_m] m sideways (positive = right); it is static and drawn into every view.\n")


@dataclass(frozen=True)
class DriverState:
    """A snapshot for scripted drivers (baselines): ground truth a learned policy never sees."""

    ego: tuple[float, float, float]
    """Ego pose (x, y, heading) in the recorded path's world frame."""
    path: RecordedPath
    """The recorded segment the episode drives on."""
    index: int
    """Index of the closest recorded pose."""
    relative: tuple[float, float, float]
    """``(lateral, longitudinal, yaw)`` of the ego from that pose."""
    speed: float
    """The ego's speed (the trace's), m/s."""
    obstacle: tuple[float, float] | None
    """``(arc length along the path, lateral offset positive right)`` of the obstacle, or None."""
    max_curvature: float
    """The action bound, 1/m."""

    @property
    def arc_m(self) -> float:
        """The ego's place along the recorded path: the closest pose's arc length plus its longitudinal offset."""
        return float(self.path.arc[self.index] + self.relative[1])


def curvature_bound(config: VistaDriving, car: CarGeometry) -> float:
    """The largest curvature of the action box ``config.action_box`` (see :class:`VistaEnvConfig`), 1/m."""
    if config.action_box == "controller":
        return car.max_curvature
    return min(car.curvature_at_steering_wheel(config.max_rotation_deg), car.max_curvature)


def episode_start(starts: StartSampler, config: VistaDriving, rng: np.random.Generator) -> tuple[int, int, int]:
    """``(trace, segment, frame)`` of an episode's start: drawn with the episode's ``rng``, or, with
    ``config.start_seed`` set, the same draw for every episode (a generator of its own, so ``rng`` keeps its state
    for the other car's placement)."""
    if config.start_seed is None:
        return starts.sample(rng)
    return starts.sample(np.random.default_rng(config.start_seed))


def pinned_start(routes: list[Route], options: dict, r: int, s: int, start: int) -> tuple[int, int, int]:
    """Apply reset ``options`` keys ``trace_index``, ``segment_index``, ``start_index`` to a drawn start (checked)."""
    unknown = set(options) - {"trace_index", "segment_index", "start_index"}
    if unknown:
        raise ValueError(f"reset options {sorted(unknown)} are not supported; use trace_index, segment_index, start_index")
    r = int(options.get("trace_index", r))
    if not 0 <= r < len(routes):
        raise ValueError(f"reset option trace_index={r} is out of range (there are {len(routes)} traces)")
    s = int(options.get("segment_index", s if s < len(routes[r].paths) else 0))
    if not 0 <= s < len(routes[r].paths):
        raise ValueError(f"reset option segment_index={s} is out of range ({len(routes[r].paths)} segments)")
    start = int(options.get("start_index", min(start, len(routes[r].paths[s]) - 2)))
    if not 0 <= start < len(routes[r].paths[s]) - 1:
        raise ValueError(f"reset option start_index={start} must leave at least one recorded frame ahead")
    return r, s, start


def action_curvature(action: np.ndarray, bound: float) -> float:
    """The curvature an action asks for, clipped to ``+-bound`` (float64: at the bound of the ``steering_limit`` box
    the steering-wheel limit is reached, never exceeded); a NaN, infinite or wrongly sized action raises."""
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.size != 1:
        raise ValueError(f"action {action!r} must hold exactly one value (curvature in 1/m)")
    if not np.isfinite(a[0]):
        raise ValueError(f"action {a[0]!r} is not a finite curvature; check the policy output for NaN/inf")
    return min(max(float(a[0]), -bound), bound)


def start_sampler(routes: list[Route], config: VistaDriving, car: CarGeometry, ahead_m: float,
                  room: str) -> StartSampler:
    """Episode starts that leave ``ahead_m`` metres (what the task places ahead, named by the setting ``room``)
    and ``config.min_steps_ahead`` steps of recorded road."""
    ahead_s = config.min_steps_ahead * car.dt
    starts = StartSampler(routes, ahead_m, ahead_s)
    if not starts:
        names = ", ".join(r.name for r in routes)
        raise ValueError(f"traces {names}: no good segment has {ahead_m:.0f} m and {ahead_s:.1f} s of road ahead of any "
                         f"frame; record longer traces, or lower {room} or min_steps_ahead")
    return starts


def obstacle_starts(routes: list[Route], config: VistaEnvConfig, car: CarGeometry, with_obstacle: bool) -> StartSampler:
    """The obstacle task's starts: road past the farthest obstacle (or two car lengths) and ``min_steps_ahead``."""
    ahead_m = config.obstacle_distance_m[1] + car.length if with_obstacle else 2.0 * car.length
    return start_sampler(routes, config, car, ahead_m, "obstacle_distance_m")


class VistaLaneEnv(gym.Env):
    __doc__ = _DOC.format(title="Data-driven lane following from a recorded drive (the paper's VISTA task, no obstacle).",
                          no_obstacle="; 0 here, there is no obstacle", obstacle="")
    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}
    with_obstacle = False
    config_class: type[VistaDriving] = VistaEnvConfig
    """The task settings this environment takes (``**task``)."""

    def __init__(self, trace_paths: list[str | Path] | None = None, obs: str = "cnn", render_mode: str | None = None,
                 **task: Any) -> None:
        self.config, self._time_limit = task_config(self, obs, render_mode, task, self.config_class)
        self.obs_kind, self.render_mode = obs, render_mode
        self.car = CarGeometry()
        self.routes: list[Route] = [load_route(p) for p in find_traces(trace_paths)]
        self._models = [CameraModel(r.camera, r.source_camera, convention=self.config.synthesis) for r in self.routes]
        # One window per trace (calibrations may differ); every window renders at the same observation shape.
        self._regions = [observation_region(r.camera, obs) for r in self.routes]
        self._region: Region = self._regions[0]
        self._max_curvature = curvature_bound(self.config, self.car)
        self.action_space = spaces.Box(-self._max_curvature, self._max_curvature, (1,), np.float32)
        self.observation_space = spaces.Box(0, 255, (*observation_shape(self._region, obs), 3), np.uint8)
        self.step_timings = dict.fromkeys(TIMING_KEYS, 0.0)
        self._route = self._path = self._loc = self._obstacle = None
        self._setup_task()

    def _setup_task(self) -> None:
        """The task's own parts: episode starts with room for the obstacle, the rules, the collider."""
        self._starts = obstacle_starts(self.routes, self.config, self.car, self.with_obstacle)
        self.rules = TaskRules(self.config, self.car)
        self._collider = EgoCollider(self.car.length, self.car.width, self.rules.buffer_m)
        self._penalized: list[np.ndarray] = []

    # -- episode -------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode; ``options`` may pin ``trace_index``, ``segment_index`` and ``start_index``."""
        super().reset(seed=seed)
        r, s, start = episode_start(self._starts, self.config, self.np_random)
        if options:
            r, s, start = pinned_start(self.routes, options, r, s, start)
        self._route_index, self._route, self._model, self._region = r, self.routes[r], self._models[r], self._regions[r]
        self._path: RecordedPath = self._route.paths[s]
        self._start = start
        self._ego = self._path.pose(start)
        self._loc: Localization = self._path.relocalize(self._ego, start)
        self._kappa, self._steps = 0.0, 0
        self._reset_task()
        return self._observe(), self._info(None)

    def _reset_task(self) -> None:
        """Place the episode's other car (the static obstacle, if any) once the ego's start is known."""
        self._obstacle = self._spawn_obstacle() if self.with_obstacle else None
        self._penalized = self._penalized_shapes()

    def _spawn_obstacle(self) -> ObstacleCar:
        """VISTA's ado-car placement: on the recorded road U[a, b] m ahead, shifted sideways by U[c, d] m."""
        distance = self.np_random.uniform(*self.config.obstacle_distance_m)
        lateral = self.np_random.uniform(*self.config.obstacle_lateral_m)
        self._obstacle_lateral = float(lateral)
        paint = PAINTS[int(self.np_random.integers(len(PAINTS)))]
        self._obstacle_arc = float(self._path.arc[self._start] + distance)
        pose = compose(self._path.pose_at_arc(self._obstacle_arc), lateral, 0.0, 0.0)
        return ObstacleCar(pose, paint, self.car.length, self.car.width, self.car.wheel_base)

    def _penalized_shapes(self) -> list[np.ndarray]:
        """What the proximity penalty counts: the obstacle's footprint, or (``well_posed``) its part on the road."""
        if self._obstacle is None:
            return []
        if not self.rules.on_road_only:
            return [self._obstacle.footprint]
        road = road_patch(self._path, self._obstacle_arc, self.rules.half_width, 2.0 * self.car.length)
        part = on_road_part(self._obstacle.footprint, road)
        return [] if part is None else [part]

    @ends_episodes
    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Steer by curvature for ``1/30`` s; see the class docstring for rewards and termination."""
        if self._loc is None:
            raise RuntimeError("call reset() before step()")
        kappa = action_curvature(action, self._max_curvature)
        clock = time.perf_counter
        t0 = clock()
        self._kappa = kappa
        self._ego = arc_step(self._ego, kappa, self._loc.speed * self.car.dt)
        self._loc = self._path.relocalize(self._ego, self._loc.index)
        self._steps += 1
        self._move_others()
        t1 = clock()
        self.step_timings["dynamics"] += t1 - t0
        obs = self._observe()
        t2 = clock()
        terminal, reward = self._outcome(kappa)
        self.step_timings["reward"] += clock() - t2
        truncated = terminal is None and self._time_limit is not None and self._steps >= self._time_limit
        return obs, reward, terminal is not None, truncated, self._info(terminal)

    def _move_others(self) -> None:
        """Advance the other cars by one step (the obstacle is static)."""

    def _outcome(self, kappa: float) -> tuple[str | None, float]:
        lateral, _, yaw = self._loc.relative
        crash = penalty = 0.0
        if self._obstacle is not None:
            crash, grown = self._collider.overlaps(self._ego, self._obstacle.footprint)
            penalty = sum(self._collider.overlaps(self._ego, shape)[1] for shape in self._penalized) \
                if self.rules.on_road_only else grown
        return self.rules.judge(StepState(lateral, yaw, kappa, crash, penalty, self._loc.at_end))

    def driver_state(self) -> DriverState:
        """What a scripted driver may know: the ego pose, the recorded path and where the obstacle stands."""
        if self._loc is None:
            raise RuntimeError("call reset() before driver_state()")
        obstacle = None if self._obstacle is None else (self._obstacle_arc, self._obstacle_lateral)
        return DriverState(self._ego, self._path, self._loc.index, self._loc.relative, self._loc.speed, obstacle,
                           self._max_curvature)

    # -- views ---------------------------------------------------------------------------------------------
    def _view(self, region: Region) -> np.ndarray:
        t0 = time.perf_counter()
        source = self._route.frames[self._path.frames[self._loc.index]]
        image = synthesize(self._model, source, self._loc.relative, region)
        t1 = time.perf_counter()
        self.step_timings["synthesis"] += t1 - t0
        if self._obstacle is not None:
            self._obstacle.draw(image, self._model, self._ego, region, yaw_offset=self._loc.relative[2])
            self.step_timings["obstacle"] += time.perf_counter() - t1
        return image

    def _observe(self) -> np.ndarray:
        return finish_observation(self._view(self._region), self.obs_kind)

    def render(self) -> np.ndarray | None:
        """The full 400x640 synthesized ego view with the obstacle (``render_mode="rgb_array"``)."""
        if self.render_mode != "rgb_array" or self._loc is None:
            return None
        return self._view(full_region(self._route.camera))

    def _info(self, terminal: str | None) -> dict:
        path, loc = self._path, self._loc
        lat, lon, yaw = loc.relative
        route_len = float(path.arc[-1] - path.arc[self._start])
        progress = float(path.arc[loc.index] + lon - path.arc[self._start])
        info = {"terminal": terminal, "completion": min(max(progress / route_len, 0.0), 1.0),
                "distance_m": max(progress, 0.0), "lateral_m": lat, "longitudinal_m": lon, "yaw_rad": yaw,
                "steering_deg": self.car.steering_wheel_deg(self._kappa), "speed_mps": loc.speed,
                "frame": int(path.frames[loc.index]), "trace": self._route.name}
        if self._obstacle is not None:
            info["obstacle_distance_m"] = self._obstacle_arc - float(path.arc[loc.index] + lon)
        return info


class VistaLaneObstacleEnv(VistaLaneEnv):
    __doc__ = _DOC.format(title="Data-driven lane following past a static obstacle car (the paper's VISTA task).",
                          no_obstacle="", obstacle=_OBSTACLE_TEXT)
    with_obstacle = True
