"""The paper's reward (eq. 3-5) and VISTA's crash test, as pure functions of poses.

``r = r_lane + r_collision`` with ``r_lane = 1 - (q_lat / Z_lat)^2`` (eq. 4; ``q_lat`` the distance from the
lane centre, ``Z_lat`` half the road width) and ``r_collision = -|Dilate(P_ego) ∩ P_other| / |P_ego|``
(eq. 5). The paper only says the ego polygon is "dilated 10-fold"; we follow the authors' published scripts:
the ego box is buffered by ``buffer_m`` (5 m) and the overlap fraction is multiplied by ``scale`` (10).
"""

from __future__ import annotations

import math

import numpy as np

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


def collision_reward(ego: np.ndarray, others: list[np.ndarray], buffer_m: float, scale: float) -> float:
    """Eq. 5 with our reading: ``-scale * sum_o |Buffer(P_ego, buffer_m) ∩ P_o| / |P_ego|``."""
    return -scale * sum(overlap_fraction(ego, o, buffer_m) for o in others)


def crashed(ego: np.ndarray, others: list[np.ndarray], threshold: float = CRASH_OVERLAP) -> bool:
    """VISTA's crash test: the undilated overlap with any other car exceeds ``threshold`` of the ego area."""
    return any(overlap_fraction(ego, o) > threshold for o in others)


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


def footprint_local(length: float, width: float) -> np.ndarray:
    """Corners (4, 2) of a ``length x width`` box centred at the origin, counter-clockwise."""
    hx, hy = length / 2.0, width / 2.0
    return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])


def step_outcome(collider: EgoCollider, ego: tuple[float, float, float], lateral_m: float, others: list[np.ndarray],
                 road_width: float, scale: float) -> tuple[bool, float]:
    """``(crashed, reward)`` of one step: VISTA's crash test and eq. 3 (the caller gives 0 on termination)."""
    crash, penalty = False, 0.0
    for other in others:
        direct, grown = collider.overlaps(ego, other)
        crash = crash or direct > CRASH_OVERLAP
        penalty += grown
    return crash, lane_reward(lateral_m, road_width) - scale * penalty
