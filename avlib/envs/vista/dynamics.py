"""Vehicle dynamics and VISTA's re-localization against the recorded (human) path.

The ego car is VISTA's kinematic bicycle driven by a perfect controller: the action is a curvature
``kappa`` (1/m), the tire angle is ``arctan(wheel_base * kappa)`` and the speed is the trace's. Under that
controller the yaw rate is ``v / L * tan(delta) = v * kappa``, so over one step of constant curvature the car
drives an exact circular arc; we integrate it in closed form instead of running an ODE solver per step.

Poses are ``(x, y, heading)`` on the ground plane, metres and radians, heading counter-clockwise from +x.
Relative states follow VISTA: ``lateral`` positive to the right, ``longitudinal`` forward, ``yaw`` positive
to the left, all of the ego expressed in the frame of a reference (human) pose.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CarGeometry:
    """VISTA's ``Car`` defaults (``agents/Car.py``)."""

    length: float = 5.0
    width: float = 2.0
    wheel_base: float = 2.78
    steering_ratio: float = 14.7
    """Steering-wheel angle per tire angle; turns the curvature into the 'rotation' the paper limits."""
    max_tire_angle: float = 0.75
    """VISTA's ``steering_bound`` in radians; bounds the curvature action."""
    dt: float = 1.0 / 30.0
    """Simulation step in seconds (VISTA's default)."""

    @property
    def max_curvature(self) -> float:
        """The largest curvature VISTA's controller realizes: ``tan(0.75) / 2.78`` = 0.3354 1/m."""
        return math.tan(self.max_tire_angle) / self.wheel_base

    def tire_angle(self, curvature: float) -> float:
        """VISTA's ``curvature2tireangle``: ``arctan(wheel_base * curvature)`` in radians."""
        return math.atan(self.wheel_base * curvature)

    def curvature_at_steering_wheel(self, degrees: float) -> float:
        """The curvature whose steering-wheel angle is ``degrees`` (inverse of :meth:`steering_wheel_deg`)."""
        return math.tan(math.radians(degrees / self.steering_ratio)) / self.wheel_base

    def steering_wheel_deg(self, curvature: float) -> float:
        """Steering-wheel angle in degrees: tire angle times the steering ratio.

        The paper ends an episode when "the steering angle exceeds 130 degrees". A tire angle can never
        reach 130 degrees (VISTA bounds it at 0.75 rad = 43 degrees), so we read it as the steering-wheel
        angle: 130 degrees / 14.7 = 8.84 degrees of tire angle, i.e. ``|curvature| > 0.0559`` 1/m.
        """
        return math.degrees(self.tire_angle(curvature)) * self.steering_ratio


def arc_step(pose: tuple[float, float, float], curvature: float, distance: float) -> tuple[float, float, float]:
    """Drive ``distance`` metres along a circle of ``curvature`` from ``pose`` (exact, any curvature incl. 0)."""
    x, y, h = pose
    a = curvature * distance
    if abs(a) < 1e-9:
        fwd, left = distance, 0.5 * a * distance
    else:
        fwd, left = math.sin(a) / curvature, (1.0 - math.cos(a)) / curvature
    c, s = math.cos(h), math.sin(h)
    return x + c * fwd - s * left, y + s * fwd + c * left, h + a


def integrate_path(times: np.ndarray, speeds: np.ndarray, curvatures: np.ndarray) -> np.ndarray:
    """Poses of the recorded car at ``times``, starting at the origin heading +x (vectorized arcs).

    As VISTA steps its copy of the human car, frame ``i`` to ``i + 1`` is driven at the speed and curvature
    sampled at frame ``i``.

    Returns:
        (n, 3) array of ``(x, y, heading)``.
    """
    ds = speeds[:-1] * np.diff(times)
    a = curvatures[:-1] * ds
    heading = np.concatenate([[0.0], np.cumsum(a)])
    # sin(a)/k = ds * sinc(a), (1 - cos a)/k = ds * sin(a/2) * sinc(a/2): stable as k -> 0.
    fwd = ds * np.sinc(a / np.pi)
    left = ds * np.sin(a / 2.0) * np.sinc(a / (2.0 * np.pi))
    c, s = np.cos(heading[:-1]), np.sin(heading[:-1])
    x = np.concatenate([[0.0], np.cumsum(c * fwd - s * left)])
    y = np.concatenate([[0.0], np.cumsum(s * fwd + c * left)])
    return np.stack([x, y, heading], axis=1)


def wrap_angle(a: float) -> float:
    """``a`` wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def relative_state(ego: tuple[float, float, float], ref: tuple[float, float, float]) -> tuple[float, float, float]:
    """``(lateral, longitudinal, yaw)`` of ``ego`` in the frame of ``ref`` (SE(2) inverse of ref times ego)."""
    dx, dy = ego[0] - ref[0], ego[1] - ref[1]
    c, s = math.cos(ref[2]), math.sin(ref[2])
    return s * dx - c * dy, c * dx + s * dy, wrap_angle(ego[2] - ref[2])


def compose(ref: tuple[float, float, float], lateral: float, longitudinal: float, yaw: float) -> tuple[float, float, float]:
    """The world pose at relative state ``(lateral, longitudinal, yaw)`` from ``ref`` (inverse of relative_state)."""
    c, s = math.cos(ref[2]), math.sin(ref[2])
    return (ref[0] + c * longitudinal + s * lateral, ref[1] + s * longitudinal - c * lateral, ref[2] + yaw)


@dataclass
class Localization:
    """Where the ego is relative to the recorded path after a step."""

    index: int
    """Segment-local index of the closest recorded pose (its frame is the synthesis source)."""
    time: float
    """Timestamp interpolated between the two closest poses (VISTA's ratio of longitudinal offsets)."""
    speed: float
    """Trace speed at ``time``: the ego's speed for the next step."""
    relative: tuple[float, float, float]
    """``(lateral, longitudinal, yaw)`` of the ego in the closest recorded pose's frame."""
    at_end: bool
    """The closest pose is the segment's last one (VISTA's ``car.done``)."""


class RecordedPath:
    """The human car's path along one good segment, rebuilt from the trace's speed and curvature only.

    Args:
        times: (m,) frame timestamps of the segment, seconds.
        speeds: (m,) trace speed at those times, m/s.
        curvatures: (m,) trace curvature at those times, 1/m.
        frames: (m,) trace frame index of each pose.
    """

    def __init__(self, times: np.ndarray, speeds: np.ndarray, curvatures: np.ndarray, frames: np.ndarray) -> None:
        self.times = np.asarray(times, dtype=np.float64)
        self.speeds = np.asarray(speeds, dtype=np.float64)
        self.curvatures = np.asarray(curvatures, dtype=np.float64)
        self.frames = np.asarray(frames, dtype=np.int64)
        self.poses = integrate_path(self.times, self.speeds, self.curvatures)
        self.arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(self.poses[:, :2], axis=0).T))])
        # Python lists make the per-step scalar look-ups several times cheaper than numpy indexing.
        self._xy = self.poses[:, :2].tolist()
        self._pose = [tuple(p) for p in self.poses.tolist()]
        self._t, self._v = self.times.tolist(), self.speeds.tolist()
        self._arc = self.arc.tolist()

    def __len__(self) -> int:
        return len(self._t)

    def pose(self, index: int) -> tuple[float, float, float]:
        """Recorded pose ``index`` as a tuple."""
        return self._pose[index]

    def pose_at_arc(self, s: float) -> tuple[float, float, float]:
        """Recorded pose at arc length ``s`` (m), linearly interpolated between frames."""
        arc = self._arc
        i = min(max(bisect.bisect_left(arc, s) - 1, 0), len(arc) - 2)
        w = (s - arc[i]) / max(arc[i + 1] - arc[i], 1e-12)
        w = min(max(w, 0.0), 1.0)
        p, q = self._pose[i], self._pose[i + 1]
        return (p[0] + w * (q[0] - p[0]), p[1] + w * (q[1] - p[1]), p[2] + w * (q[2] - p[2]))

    def _dist2(self, ego: tuple[float, float, float], i: int) -> float:
        x, y = self._xy[i]
        return (ego[0] - x) ** 2 + (ego[1] - y) ** 2

    def relocalize(self, ego: tuple[float, float, float], index: int) -> Localization:
        """VISTA's ``step_dynamics`` re-localization, starting from the previous closest pose ``index``.

        The recorded pose is stepped forward while its distance to the ego keeps falling; it stops at the
        first increase. The closest pose gives the frame and the relative state; the timestamp is
        interpolated between the two closest poses by the ratio of the ego's longitudinal offsets.
        """
        last = len(self) - 1
        d = self._dist2(ego, index)
        while index < last:
            d_next = self._dist2(ego, index + 1)
            if d_next >= d:
                break
            index, d = index + 1, d_next
        other = index + 1 if index < last else index - 1
        if 0 < index < last and self._dist2(ego, index - 1) < self._dist2(ego, index + 1):
            other = index - 1
        rel = relative_state(ego, self._pose[index])
        lon_other = relative_state(ego, self._pose[other])[1]
        denom = rel[1] - lon_other
        w = min(max(rel[1] / denom, 0.0), 1.0) if abs(denom) > 1e-12 else 0.0
        time = self._t[index] + w * (self._t[other] - self._t[index])
        speed = self._v[index] + w * (self._v[other] - self._v[index])
        return Localization(index, time, speed, rel, index >= last)
