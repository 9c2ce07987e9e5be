"""Scripted drivers of the VISTA-style tasks: pure pursuit on the recorded path, around the obstacle, past a lead car.

They see the ground truth (:meth:`avlib.envs.vista.env.VistaLaneEnv.driver_state`), not the camera, and give the
learning curves their reference lines (:mod:`avlib.baselines`; the task registry :mod:`avlib.envs.tasks` names them).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from avlib.envs.vista.dynamics import compose

if TYPE_CHECKING:
    from avlib.envs.vista.env import DriverState

PASS_CLEARANCE_M = 2.1
"""Centre-to-centre lateral distance the avoider keeps from the obstacle (the cars are 2 m wide)."""


def pursuit_curvature(ego: tuple[float, float, float], target: tuple[float, float]) -> float:
    """Pure pursuit: the curvature of the circle from ``ego`` (x, y, heading) through ``target`` (x, y)."""
    dx, dy = target[0] - ego[0], target[1] - ego[1]
    left = -math.sin(ego[2]) * dx + math.cos(ego[2]) * dy
    return 2.0 * left / max(dx * dx + dy * dy, 1e-6)


def avoid_offset(arc_m: float, obstacle: tuple[float, float] | None, half_width: float) -> float:
    """Lateral target (positive right) of the avoider at ``arc_m``: swerve within 30 m before to 8 m after the obstacle.

    The side with more road is taken; the offset is ``PASS_CLEARANCE_M`` from the obstacle's centre, kept on the
    road (an obstacle that leaves room is passed with less swerve), ramped in and out with a smooth step.
    """
    if obstacle is None:
        return 0.0
    obs_arc, obs_lat = obstacle
    side = -1.0 if obs_lat >= 0.0 else 1.0  # obstacle right (positive): pass on the left
    target = obs_lat + side * PASS_CLEARANCE_M
    limit = half_width - 0.05
    target = min(max(target, -limit), limit)
    if abs(target - obs_lat) >= PASS_CLEARANCE_M and abs(obs_lat) >= PASS_CLEARANCE_M:
        target = 0.0  # the obstacle leaves the lane centre free
    before, after = obs_arc - arc_m, arc_m - obs_arc
    if before > 30.0 or after > 8.0 + 10.0:
        return 0.0
    ramp = 1.0 if -8.0 <= before <= 15.0 else (30.0 - before) / 15.0 if before > 15.0 else (18.0 - after) / 10.0
    ramp = min(max(ramp, 0.0), 1.0)
    return target * ramp * ramp * (3.0 - 2.0 * ramp)


class VistaPursuit:
    """Pure pursuit on the recorded path of a VISTA env (optionally around the obstacle).

    Args:
        lookahead_s: look-ahead time; the look-ahead distance is ``max(5 m, lookahead_s x speed)``.
        avoid: follow :func:`avoid_offset` instead of the path itself.
    """

    def __init__(self, lookahead_s: float = 0.8, avoid: bool = False) -> None:
        self.lookahead_s, self.avoid = lookahead_s, avoid

    def __call__(self, env: Any) -> np.ndarray:
        state: DriverState = env.unwrapped.driver_state()
        path = state.path
        arc = state.arc_m
        ahead = arc + max(5.0, self.lookahead_s * state.speed)
        offset = avoid_offset(ahead, state.obstacle, env.unwrapped.rules.half_width) if self.avoid else 0.0
        target = compose(path.pose_at_arc(ahead), offset, 0.0, 0.0)
        kappa = min(max(pursuit_curvature(state.ego, target[:2]), -state.max_curvature), state.max_curvature)
        return np.array([kappa], np.float32)


    def reset(self, env: Any) -> None:
        """Nothing to forget between episodes."""


class VistaOvertaker:
    """The overtaking task's scripted driver: pure pursuit into the passing lane at once, past the lead car, and
    back once its rear clears the lead's front by ``clearance_m``; its curvature stays within ``steer_share`` of
    the steering limit, so a lane change never ends the episode by ``max_rotation``.
    """

    def __init__(self, lookahead_s: float = 1.2, clearance_m: float = 2.0, steer_share: float = 0.9) -> None:
        self.lookahead_s, self.clearance_m, self.steer_share = lookahead_s, clearance_m, steer_share
        self._returning = False

    def reset(self, env: Any) -> None:
        """Start each episode heading for the passing lane."""
        self._returning = False

    def __call__(self, env: Any) -> np.ndarray:
        task = env.unwrapped
        state: DriverState = task.driver_state()
        path = state.path
        arc = state.arc_m
        lead_arc = state.obstacle[0]
        self._returning = self._returning or lead_arc - arc <= -(task.car.length + self.clearance_m)
        offset = 0.0 if self._returning else -task.config.lane_width
        ahead = arc + max(5.0, self.lookahead_s * state.speed)
        target = compose(path.pose_at_arc(ahead), offset, 0.0, 0.0)
        bound = min(state.max_curvature, self.steer_share * task.rules.steering.curvature_limit)
        return np.array([min(max(pursuit_curvature(state.ego, target[:2]), -bound), bound)], np.float32)


def avoider() -> VistaPursuit:
    """The obstacle task's ``avoider``: pure pursuit on a path that swerves around the obstacle (:func:`avoid_offset`)."""
    return VistaPursuit(avoid=True)
