"""The paper's reward (eq. 3-5) and VISTA's crash test, as pure functions of poses.

``r = r_lane + r_collision`` with ``r_lane = 1 - (q_lat / Z_lat)^2`` (eq. 4; ``q_lat`` the distance from the
lane centre, ``Z_lat`` half the road width) and ``r_collision = -|Dilate(P_ego) ∩ P_other| / |P_ego|``
(eq. 5). The paper only says the ego polygon is "dilated 10-fold"; we follow the authors' published scripts:
the ego box is buffered by ``buffer_m`` (5 m) and the overlap fraction is multiplied by ``scale`` (10). Two more
readings of eq. 5 are settings: what the overlap is divided by (``collision_denominator``: the car's own area, or
the buffered box's as the authors' scripts) and a floor on each step's reward (``reward_floor``).
:class:`TaskRules` also holds the ``well_posed`` variant and the readings of the steering limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from avlib.envs.vista.dynamics import compose

if TYPE_CHECKING:
    from avlib.envs.vista.config import VistaDriving, VistaEnvConfig
    from avlib.envs.vista.dynamics import CarGeometry, RecordedPath

CRASH_OVERLAP = 0.05
"""VISTA's ``overlap_threshold``: a crash is ``|P_ego ∩ P_other| / |P_ego| > 0.05``."""


def lane_reward(lateral_m: float, road_width: float) -> float:
    """Eq. 4: ``1 - (|lateral| / (road_width / 2))^2``."""
    return 1.0 - (abs(lateral_m) / (road_width / 2.0)) ** 2


def _radius(corners: np.ndarray) -> tuple[np.ndarray, float]:
    centre = corners.mean(0)
    return centre, float(np.sqrt(((corners - centre) ** 2).sum(1).max()))


def _near(a: np.ndarray, b: np.ndarray, margin: float) -> bool:
    """Cheap bounding-circle test so shapely only runs when the two boxes can touch."""
    ca, ra = _radius(a)
    cb, rb = _radius(b)
    return math.dist(ca, cb) <= ra + rb + margin


def overlap_fraction(ego: np.ndarray, other: np.ndarray, buffer_m: float = 0.0) -> float:
    """``|Buffer(P_ego, buffer_m) ∩ P_other| / |P_ego|`` for two polygons given by corners (k, 2)."""
    if not _near(ego, other, buffer_m):
        return 0.0
    from shapely import Polygon

    p_ego, p_other = Polygon(ego), Polygon(other)
    grown = p_ego.buffer(buffer_m) if buffer_m > 0 else p_ego
    return float(grown.intersection(p_other).area / p_ego.area)


class EgoCollider:
    """:func:`overlap_fraction` for the ego box, fast: the buffered box is built once in the ego's own frame.

    Each query moves the other car's corners into the ego frame; a bounding-circle test skips shapely when the
    cars are too far apart to touch, which is nearly always.
    """

    def __init__(self, length: float, width: float, buffer_m: float) -> None:
        from shapely import Polygon, prepare

        self.half = (length / 2.0, width / 2.0)
        self.buffer_m = buffer_m
        self.area = length * width
        self.radius = math.hypot(*self.half)
        self._buffered = Polygon(footprint_local(length, width)).buffer(buffer_m) if buffer_m > 0 else None
        if self._buffered is not None:
            prepare(self._buffered)

    def overlaps(self, ego: tuple[float, float, float], other: np.ndarray) -> tuple[float, float]:
        """``(|P_ego ∩ P_other|, |Buffer(P_ego) ∩ P_other|)`` divided by ``|P_ego|``; ``other`` is (k, 2) corners."""
        centre = other.mean(0)
        other_r = float(np.sqrt(((other - centre) ** 2).sum(1).max()))
        gap = math.hypot(centre[0] - ego[0], centre[1] - ego[1]) - self.radius - other_r
        if gap > self.buffer_m:
            return 0.0, 0.0
        import shapely

        c, s = math.cos(ego[2]), math.sin(ego[2])
        local = shapely.Polygon((other - ego[:2]) @ np.array([[c, -s], [s, c]]))
        hx, hy = self.half
        direct = shapely.clip_by_rect(local, -hx, -hy, hx, hy).area / self.area if gap <= 0.0 else 0.0
        grown = self._buffered.intersection(local).area / self.area if self._buffered is not None else direct
        return float(direct), float(grown)


def buffered_area(length: float, width: float, buffer_m: float) -> float:
    """Area of a ``length x width`` box buffered by ``buffer_m`` (shapely's round buffer, as VISTA's footprints)."""
    from shapely import Polygon

    box = Polygon(footprint_local(length, width))
    return float((box.buffer(buffer_m) if buffer_m > 0 else box).area)


def footprint_local(length: float, width: float) -> np.ndarray:
    """Corners (4, 2) of a ``length x width`` box centred at the origin, counter-clockwise."""
    hx, hy = length / 2.0, width / 2.0
    return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


class SteeringLimit:
    """The paper's "steering angle beyond 130 degrees", in the reading ``config.rotation_limit`` picks."""

    def __init__(self, config: VistaDriving, car: CarGeometry) -> None:
        self.by_heading = config.rotation_limit == "heading"
        self.curvature_limit = car.curvature_at_steering_wheel(config.max_rotation_deg)
        """``|kappa|`` beyond which the steering-wheel reading of the 130-degree limit ends the episode."""
        self.heading_limit = math.radians(config.max_heading_deg)

    def exceeded(self, curvature: float, yaw_rad: float) -> bool:
        """Whether this step's curvature (or, by ``heading``, the ego's relative yaw) is beyond the limit."""
        return abs(yaw_rad) > self.heading_limit if self.by_heading else abs(curvature) > self.curvature_limit


FAILURES = ("crash", "out_of_lane", "max_rotation")
"""Terminal causes that are the agent's failure (``route_end`` is the recording running out)."""


@dataclass(frozen=True)
class StepState:
    """What one step of the VISTA task is judged on, however the simulator computed it."""

    lateral_m: float
    """Ego offset from the recorded path (positive right)."""
    yaw_rad: float
    """Ego heading relative to the closest recorded pose."""
    curvature: float
    """The curvature the ego steered this step (1/m)."""
    crash_overlap: float
    """``|P_ego ∩ P_obstacle| / |P_ego|`` (undilated, whole obstacle)."""
    penalty_overlap: float
    """``|Buffer(P_ego, rules.buffer_m) ∩ P_penalized| / |P_ego|``: the whole obstacle (``paper``) or its on-road
    part (``well_posed``)."""
    at_route_end: bool
    """The closest recorded pose is the segment's last."""


class TaskRules:
    """Termination and reward of the VISTA task (paper eq. 3-5 and its readings), one implementation for every
    simulator that runs the task (avlib's env and the real-VISTA adapter).

    Causes are checked in the order crash, out_of_lane, max_rotation, route_end. The ``paper`` reward gives 0 on
    every terminating step; ``well_posed`` gives ``-failure_penalty`` when the cause is a failure. Under ``paper``
    the proximity penalty is divided by ``collision_denominator``'s area and a non-terminal step's reward is
    raised to ``reward_floor`` when one is set.
    """

    def __init__(self, config: VistaEnvConfig, car: CarGeometry) -> None:
        self.config = config
        self.half_width = config.road_width / 2.0
        self.steering = SteeringLimit(config, car)
        wp = config.well_posed
        self.well_posed = config.reward == "well_posed"
        self.buffer_m = wp.collision_buffer_m if self.well_posed else config.collision_buffer_m
        """Dilation of the ego polygon in the proximity penalty."""
        self.scale = wp.collision_scale if self.well_posed else config.collision_scale
        self.failure_reward = -wp.failure_penalty if self.well_posed else 0.0
        self.on_road_only = self.well_posed
        """Penalize only the part of the obstacle that stands on the road."""
        by_box = not self.well_posed and config.collision_denominator == "buffered"
        self.penalty_factor = self.scale * (car.length * car.width / buffered_area(car.length, car.width, self.buffer_m)
                                            if by_box else 1.0)
        """Reward per unit of ``StepState.penalty_overlap`` (a fraction of the car's area): ``scale``, times the car's
        area over the buffered box's when the overlap is divided by the buffered box."""
        self.floor = None if self.well_posed else config.reward_floor
        """Lowest reward of a non-terminal step (None: no floor)."""

    def judge(self, state: StepState) -> tuple[str | None, float]:
        """``(terminal cause or None, reward)`` of one step."""
        if state.crash_overlap > CRASH_OVERLAP:
            terminal = "crash"
        elif abs(state.lateral_m) > self.half_width:
            terminal = "out_of_lane"
        elif self.steering.exceeded(state.curvature, state.yaw_rad):
            terminal = "max_rotation"
        elif state.at_route_end:
            terminal = "route_end"
        else:
            reward = lane_reward(state.lateral_m, self.config.road_width) - self.penalty_factor * state.penalty_overlap
            return None, reward if self.floor is None else max(reward, self.floor)
        return terminal, (self.failure_reward if terminal in FAILURES else 0.0)


def road_patch(path: RecordedPath, arc_m: float, half_width: float, reach_m: float) -> np.ndarray:
    """Polygon corners (k, 2) of the road (``+-half_width`` about the recorded path) within ``reach_m`` of ``arc_m``."""

    s = np.linspace(max(arc_m - reach_m, 0.0), min(arc_m + reach_m, float(path.arc[-1])), 24)
    poses = [path.pose_at_arc(float(v)) for v in s]
    left = [compose(p, -half_width, 0.0, 0.0)[:2] for p in poses]
    right = [compose(p, half_width, 0.0, 0.0)[:2] for p in poses]
    return np.array(left + right[::-1])


def on_road_part(footprint: np.ndarray, road: np.ndarray) -> np.ndarray | None:
    """Corners of ``footprint ∩ road`` (None when nothing of the footprint is on the road)."""
    from shapely import Polygon

    part = Polygon(footprint).intersection(Polygon(road))
    if part.is_empty or part.area <= 0.0 or part.geom_type != "Polygon":
        return None
    return np.asarray(part.exterior.coords)[:-1]
