"""The paper's task wired onto VISTA 2.0.6's ``MultiAgentBase``: build, reset at a given frame, step, judge.

VISTA's own pieces do the simulation (``Car.step_dynamics`` re-localization, ``Camera`` view synthesis, the
ado car's placement on the ego's look-ahead road, ``misc.agent2poly`` footprints); this module only chooses
where an episode starts (avlib's start candidates, so both simulators can start at the same frame) and where
VISTA's placement puts the obstacle (the distance and lateral offset avlib's env draws), seeds VISTA's other
random draws (the car's mesh and paint) from the env's generator, and scores a step as avlib's env does.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from avlib.envs.vista.config import VistaEnvConfig
from avlib.envs.vista.dynamics import CarGeometry
from avlib.envs.vista.reward import CRASH_OVERLAP, StepState, TaskRules
from avlib.envs.vista.routes import Route, load_route
from avlib.envs.vista_real.compat import release_renderer
from avlib.envs.vista_real.meshes import default_mesh_dir


def load_route_paths(path: Path) -> Route:
    """A :class:`Route` with the recorded paths and curvatures but no decoded frames (VISTA reads the video)."""

    return load_route(path, decode_frames=False)


def _road_buffer(routes: list[Route], ahead_m: float) -> int:
    """Frames VISTA's look-ahead road must hold so the obstacle distance is on it (it fills half ahead)."""
    speeds = np.concatenate([p.speeds for r in routes for p in r.paths])
    dts = np.concatenate([np.diff(p.times) for r in routes for p in r.paths if len(p) > 1])
    slow = max(float(np.percentile(speeds, 5)), 2.5)
    per_frame = slow * float(np.median(dts)) if dts.size else slow / 30.0
    return 2 * (int(math.ceil(ahead_m / per_frame)) + 10)


def build_task(trace_paths: list[Path], routes: list[Route], size: tuple[int, int], config: VistaEnvConfig,
               car: CarGeometry, mesh_dir: str | Path | None) -> Any:
    """VISTA's ``MultiAgentBase`` with the ego (camera, look-ahead road) and one static ado car."""
    from vista.tasks import MultiAgentBase

    ahead = config.obstacle_distance_m[1] + car.length
    ego = {"length": car.length, "width": car.width, "wheel_base": car.wheel_base, "steering_ratio": car.steering_ratio,
           "lookahead_road": True, "road_buffer_size": _road_buffer(routes, ahead)}
    ado = {"length": car.length, "width": car.width, "wheel_base": car.wheel_base, "steering_ratio": car.steering_ratio,
           "lookahead_road": False}
    camera = {"type": "camera", "name": "camera_front", "size": tuple(size), "depth_mode": "FIXED_PLANE",
              "use_lighting": False}
    task_config = {"n_agents": 2, "mesh_dir": str(mesh_dir or default_mesh_dir()), "overlap_threshold": CRASH_OVERLAP,
                   "init_dist_range": list(config.obstacle_distance_m),
                   "init_lat_noise_range": list(config.obstacle_lateral_m), "init_yaw_noise_range": [0.0, 0.0]}
    return MultiAgentBase([str(p) for p in trace_paths], {"road_width": config.road_width}, [ego, ado], [[camera], []],
                          task_config, logging_level="ERROR")


def vista_pointer(trace: Any, frame_number: int) -> tuple[int, int]:
    """VISTA's (segment index, index within the segment) of trace frame ``frame_number``."""
    for s, frames in enumerate(trace.good_frames["camera_front"]):
        hit = np.flatnonzero(np.asarray(frames) == frame_number)
        if hit.size:
            return s, int(hit[0])
    raise ValueError(f"{trace.trace_path}: frame {frame_number} is not a good frame for VISTA; its good-frame rules "
                     "disagree with avlib's for this trace")


class _GivenDraws:
    """Stands in for ``MultiAgentBase._rng`` during one placement: its ``uniform`` draws return given values in turn."""

    def __init__(self, *values: float) -> None:
        self._values = iter(values)

    def uniform(self, low: float, high: float) -> float:
        return float(next(self._values))


def reset_task(task: Any, trace_index: int, frame_number: int, seed: int, obstacle_m: tuple[float, float]) -> None:
    """``MultiAgentBase.reset`` at a chosen frame, the ado car placed at ``obstacle_m``, other draws seeded by ``seed``.

    ``obstacle_m`` is ``(straight-line distance ahead, lateral offset positive right)``: VISTA's placement rule
    (the look-ahead road's pose nearest that distance from the ego, shifted sideways) takes these values instead
    of its own uniform draws of distance, lateral and yaw noise (in that order in 2.0.6; the yaw noise range is
    0). The car's mesh, paint and material come from numpy's global generator, seeded by ``seed`` and restored
    afterwards.
    """
    trace = task.world.traces[trace_index]
    segment, index = vista_pointer(trace, frame_number)
    task.set_seed(seed)
    for agent in task.world.agents:
        agent.reset(trace_index, segment, index, step_sensors=False)
    ego, ado = task.world.agents
    generator, task._rng = task._rng, _GivenDraws(*obstacle_m, 0.0)
    try:
        task._randomly_place_agent(ado)
    finally:
        task._rng = generator
    saved = np.random.get_state()  # noqa: NPY002  (MeshLib draws from the legacy global generator)
    try:
        np.random.seed(seed)  # noqa: NPY002
        task._reset_meshlib()
    finally:
        np.random.set_state(saved)  # noqa: NPY002
    # MeshLib also sets the footprint from the mesh; the pack's cars are 5 m x 2 m like avlib's.
    task._sensor_capture()


def step_dynamics(task: Any, curvature: float, dt: float) -> None:
    """One VISTA dynamics step: the ego at the trace's speed, the ado car standing still."""
    ego, ado = task.world.agents
    ego.step_dynamics(np.array([curvature, ego.human_speed]), dt=dt)
    if not ado.done:
        ado.step_dynamics(np.array([0.0, 0.0]), dt=dt)


def capture(task: Any) -> None:
    """VISTA's sensor step: place the ado mesh relative to the ego's closest recorded pose and render."""
    task._sensor_capture()


def overlaps(task: Any, buffer_m: float) -> tuple[float, float]:
    """``(|P_ego ∩ P_ado|, |Buffer(P_ego, buffer_m) ∩ P_ado|) / |P_ego|`` with VISTA's footprints."""
    from vista.utils import misc

    ego, ado = task.world.agents
    ref = ego.human_dynamics
    p_ego, p_ado = misc.agent2poly(ego, ref), misc.agent2poly(ado, ref)
    if p_ego.distance(p_ado) > buffer_m:
        return 0.0, 0.0
    grown = p_ego.buffer(buffer_m) if buffer_m > 0 else p_ego
    return float(p_ego.intersection(p_ado).area / p_ego.area), float(grown.intersection(p_ado).area / p_ego.area)


def outcome(task: Any, curvature: float, rules: TaskRules) -> tuple[str | None, float]:
    """(terminal cause or None, reward) by avlib's rules (:class:`~avlib.envs.vista.reward.TaskRules`), from VISTA's
    state and footprints."""
    ego = task.ego_agent
    lateral, _, yaw = (float(v) for v in ego.relative_state.numpy())
    direct, grown = overlaps(task, rules.buffer_m)
    return rules.judge(StepState(lateral, yaw, curvature, direct, grown, bool(ego.done)))


def close_task(task: Any) -> None:
    """Close the ffmpeg pipes and the offscreen renderer VISTA opened."""

    for agent in task.world.agents:
        for sensor in agent.sensors:
            for stream in getattr(sensor, "streams", {}).values():
                stream.close()
            synth = getattr(sensor, "view_synthesis", None)
            if synth is not None:
                release_renderer(synth._renderer)
