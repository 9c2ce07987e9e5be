"""Closed centre lines: arc length, projection, and procedural track shapes generated from a seed.

A :class:`TrackCenterline` is the one geometric object the environment reasons about: progress, laps, lateral offset,
the lane reward and the scripted driver all come from it, for generated tracks and for Racecar-Gym scene folders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SHAPES = ("austria", "oval", "hairpin", "ring")
"""Names of the generated track shapes."""

MIN_RADIUS_M = 2.5
"""Tightest allowed corner; the car's own turning radius is about 1.5 m (0.325 m / tan 0.21)."""


@dataclass(frozen=True)
class TrackCenterline:
    """A closed centre line resampled at (nearly) even spacing.

    Attributes:
        xy: (N, 2) points in metres, in driving order; the segment from the last point back to the first closes it.
        s: (N,) arc length of each point from point 0.
        tangent, normal: (N, 2) unit vectors; ``normal`` points to the left of the driving direction.
        half_width: (N,) distance from the centre line to the lane edge, in metres.
        length: total arc length of the closed curve.
    """

    xy: np.ndarray
    s: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    half_width: np.ndarray
    length: float

    @classmethod
    def from_points(cls, points: np.ndarray, half_width: float | np.ndarray, spacing: float = 0.05) -> TrackCenterline:
        """Resample a closed polyline (first point not repeated) at ``spacing`` metres."""
        points = np.asarray(points, dtype=np.float64)
        closed = np.vstack([points, points[:1]])
        seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        length = float(cum[-1])
        n = max(int(round(length / spacing)), 8)
        s = np.arange(n) * (length / n)
        xy = np.column_stack([np.interp(s, cum, closed[:, 0]), np.interp(s, cum, closed[:, 1])])
        widths = np.broadcast_to(np.asarray(half_width, dtype=np.float64), (len(points),))
        hw = np.interp(s, cum, np.concatenate([widths, widths[:1]]))
        # Central differences over the closed curve give tangents that do not lag the driving direction.
        tangent = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
        tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
        normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
        return cls(xy, s, tangent, normal, hw, length)

    def __len__(self) -> int:
        return len(self.s)

    def nearest_index(self, xy: np.ndarray, hint: int | None = None, window: int = 40) -> int:
        """Index of the centre-line point nearest to ``xy``; searches only ``hint`` +- ``window`` when given."""
        if hint is None:
            return int(np.argmin(np.sum((self.xy - xy) ** 2, axis=1)))
        idx = (hint + np.arange(-window, window + 1)) % len(self)
        return int(idx[np.argmin(np.sum((self.xy[idx] - xy) ** 2, axis=1))])

    def project(self, xy: np.ndarray, hint: int | None = None) -> tuple[float, float, int]:
        """Arc length ``s`` and signed lateral offset ``d`` (left positive) of a point, plus the nearest index.

        The point is projected on the segment after the nearest vertex, or the one before when it falls behind it.
        """
        i = self.nearest_index(xy, hint)
        n = len(self)
        for a in (i, (i - 1) % n):
            b = (a + 1) % n
            seg = self.xy[b] - self.xy[a]
            seg_len2 = float(seg @ seg)
            t = float((xy - self.xy[a]) @ seg) / seg_len2
            if 0.0 <= t <= 1.0 or a != i:
                t = min(max(t, 0.0), 1.0)
                foot = self.xy[a] + t * seg
                off = xy - foot
                d = float(np.hypot(off[0], off[1]))
                if seg[0] * off[1] - seg[1] * off[0] < 0:
                    d = -d
                s = (self.s[a] + t * np.sqrt(seg_len2)) % self.length
                return float(s), d, i
        raise AssertionError("unreachable")

    def pose_at(self, s: float) -> tuple[np.ndarray, float]:
        """Point and heading (rad) of the centre line at arc length ``s``."""
        i = int(np.searchsorted(self.s, s % self.length, side="right") - 1)
        t = self.tangent[i]
        return self.xy[i].copy(), float(np.arctan2(t[1], t[0]))

    def offset(self, d: np.ndarray | float) -> np.ndarray:
        """The curve shifted sideways by ``d`` metres (left positive); ``d`` may vary per point."""
        return self.xy + self.normal * np.asarray(d, dtype=np.float64).reshape(-1, 1)

    def curvature(self) -> np.ndarray:
        """Signed curvature (1/m) at every point, from the turn of the tangent between neighbours."""
        t0, t1 = np.roll(self.tangent, 1, axis=0), np.roll(self.tangent, -1, axis=0)
        ang = np.arctan2(t0[:, 0] * t1[:, 1] - t0[:, 1] * t1[:, 0], np.sum(t0 * t1, axis=1))
        ds = np.linalg.norm(np.roll(self.xy, -1, axis=0) - np.roll(self.xy, 1, axis=0), axis=1)
        return ang / ds


def _periodic_spline(ctrl: np.ndarray, samples: int = 4000) -> np.ndarray:
    """Dense points of a closed C2 cubic spline through control points (chord-length parameter)."""
    from scipy.interpolate import CubicSpline

    closed = np.vstack([ctrl, ctrl[:1]])
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])
    spline = CubicSpline(u, closed, bc_type="periodic")
    return spline(np.linspace(0.0, u[-1], samples, endpoint=False))


def _stadium(straight: float, r_start: float, r_end: float, n: int = 2000) -> np.ndarray:
    """A belt around two circles (radii ``r_start`` at x=0 and ``r_end`` at x=``straight``), counter-clockwise."""
    # External tangents of two circles: the belt leaves each circle at angle +-(pi/2 + alpha).
    alpha = np.arcsin((r_start - r_end) / straight)
    a_end = np.linspace(-np.pi / 2 + alpha, np.pi / 2 - alpha, n // 2)
    a_start = np.linspace(np.pi / 2 - alpha, 3 * np.pi / 2 + alpha, n // 2)
    end_arc = np.column_stack([straight + r_end * np.cos(a_end), r_end * np.sin(a_end)])
    start_arc = np.column_stack([r_start * np.cos(a_start), r_start * np.sin(a_start)])
    return np.vstack([end_arc, start_arc])


# An outline loosely following the Red Bull Ring (counter-clockwise here): a long start straight, a tight uphill
# corner, a long run to a hairpin, then a fast sweeping infield back to the straight. Units: metres.
_AUSTRIA = 1.1 * np.array([
    [0.0, 0.0], [8.0, 0.0], [15.0, 0.0], [19.0, 1.5], [19.5, 4.5], [16.0, 8.0], [13.0, 10.8], [11.2, 13.2], [8.2, 14.8],
    [5.2, 13.6], [5.0, 10.5], [3.8, 8.0], [1.0, 7.6], [-1.5, 9.4], [-4.2, 8.8], [-5.8, 5.2], [-4.8, 1.6],
])


def _smooth_to_radius(points: np.ndarray, min_radius: float) -> np.ndarray:
    """Gaussian-smooth a closed curve just enough that no corner is tighter than ``min_radius``.

    Smoothing keeps the character of the outline (its straights and the order of its corners) while opening up the
    corners a spline through hand-placed points makes too tight.
    """
    from scipy.ndimage import gaussian_filter1d

    coarse = TrackCenterline.from_points(points, 1.0, spacing=0.25).xy
    for sigma in np.arange(0.0, 40.0, 1.0):
        smooth = _periodic_spline(gaussian_filter1d(coarse, sigma, axis=0, mode="wrap") if sigma > 0 else coarse)
        if np.max(np.abs(TrackCenterline.from_points(smooth, 1.0).curvature())) <= 1.0 / min_radius:
            break
    return smooth


def _raw_shape(name: str, rng: np.random.Generator) -> np.ndarray:
    """Dense closed points of one shape, randomised by ``rng``."""
    if name == "ring":
        theta = np.linspace(0.0, 2 * np.pi, 2000, endpoint=False)
        radius = rng.uniform(6.5, 7.5) * (1 + sum(rng.uniform(-0.06, 0.06) * np.sin(k * theta + rng.uniform(0, 2 * np.pi))
                                                  for k in (2, 3)))
        return np.column_stack([radius * np.cos(theta), radius * np.sin(theta)])
    if name == "oval":
        r = rng.uniform(4.0, 4.8)
        return _stadium(rng.uniform(9.0, 12.0), r, r)
    if name == "hairpin":
        return _stadium(rng.uniform(13.0, 15.0), rng.uniform(5.0, 5.8), rng.uniform(2.7, 3.0))
    if name == "austria":
        ctrl = _AUSTRIA + rng.uniform(-0.3, 0.3, size=_AUSTRIA.shape)
        return _smooth_to_radius(_periodic_spline(ctrl * rng.uniform(0.97, 1.03)), MIN_RADIUS_M + 0.1)
    raise ValueError(f"unknown track shape {name!r}; choose one of {', '.join(SHAPES)} or a Racecar-Gym scene folder")


def _start_at_origin(points: np.ndarray) -> np.ndarray:
    """Rotate and shift a closed curve so that point 0 sits at the origin heading +x (Racecar-Gym's grid start)."""
    heading = points[1] - points[-1]
    angle = -np.arctan2(heading[1], heading[0])
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    return (points - points[0]) @ rot.T


def self_clearance(line: TrackCenterline, reach: float = 6.0) -> float:
    """Smallest distance (capped at ``reach``) between two parts of the curve that do not belong to one bend.

    Two points closer than ``reach`` count as separate parts when the curve between them is longer than a half
    circle over that gap (pi/2 x ``reach``): no bend allowed by :data:`MIN_RADIUS_M` connects them that way.
    """
    from scipy.spatial import cKDTree

    pairs = cKDTree(line.xy).query_pairs(r=reach, output_type="ndarray")
    if len(pairs) == 0:
        return reach
    along = np.abs(line.s[pairs[:, 0]] - line.s[pairs[:, 1]])
    along = np.minimum(along, line.length - along)
    far = pairs[along > 0.5 * np.pi * reach]
    if len(far) == 0:
        return reach
    return float(np.min(np.linalg.norm(line.xy[far[:, 0]] - line.xy[far[:, 1]], axis=1)))


def generate_track(name: str, seed: int, half_width: float = 1.0, clearance: float = 3.4) -> TrackCenterline:
    """A closed track of shape ``name`` drawn from ``seed``; the same (name, seed) always gives the same track.

    Draws are rejected when a corner is tighter than :data:`MIN_RADIUS_M` or when two parts of the track come
    closer than ``clearance`` metres (walls would overlap); up to 50 draws are tried.
    """
    rng = np.random.default_rng(seed)
    for _ in range(50):
        line = TrackCenterline.from_points(_start_at_origin(_raw_shape(name, rng)), half_width)
        if np.max(np.abs(line.curvature())) <= 1.0 / MIN_RADIUS_M and self_clearance(line) >= clearance:
            return line
    raise ValueError(f"track shape {name!r} with seed {seed}: no valid draw in 50 tries; try another seed")
