"""Road geometry of the synthetic worlds: centre lines from curvature profiles, and the roadside objects.

Everything here is plain numpy and deterministic: a road id fixes its centre line and its objects, so the
forward and reverse recordings of one road drive through the same world.
"""

from __future__ import annotations

import math

import numpy as np

ROADS = ("1", "2", "straight")
LANE_WIDTH = 4.0
"""m; VISTA's ``road_width`` (the reward's Z_lat is half of it). The roads have two such lanes."""
VERGE_WIDTH = 2.5
"""m of gravel shoulder beyond each edge line."""
ROAD_LENGTH = 1500.0
"""m; long enough for a 100 s drive at 12 m/s with the view ahead; longer drives extend it."""


class RoadPolyline:
    """An open road polyline (a centre line, or a lane or edge line by :meth:`offset`) with arc length and
    heading; :meth:`project` maps points to (s, lateral, heading).

    Not the Racecar track's closed, evenly resampled centre line (:mod:`avlib.envs.racecar.track`).
    """

    def __init__(self, points: np.ndarray) -> None:
        self.points = np.asarray(points, dtype=np.float64)
        if self.points.ndim != 2 or self.points.shape[1] != 2 or len(self.points) < 2:
            raise ValueError(f"RoadPolyline: need an (n>=2, 2) array of points, got {self.points.shape}")
        seg = np.diff(self.points, axis=0)
        self._seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self.s = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        self._seg_dir = seg / np.maximum(self._seg_len, 1e-12)[:, None]
        self.heading = np.unwrap(np.arctan2(np.r_[seg[:, 1], seg[-1, 1]], np.r_[seg[:, 0], seg[-1, 0]]))

    @property
    def length(self) -> float:
        """Total arc length in m."""
        return float(self.s[-1])

    def at(self, s: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(xy, heading) at arc length(s) ``s`` (clamped to the line)."""
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        xy = np.stack([np.interp(s, self.s, self.points[:, 0]), np.interp(s, self.s, self.points[:, 1])], -1)
        return xy, np.interp(s, self.s, self.heading)

    def project(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest point on the line for each point of ``xy`` ((2,) or (m, 2)).

        Returns:
            ``(s, lateral_m, heading)``: arc length of the foot point, signed distance (positive = left of the
            line's direction, world frame CCW), and the line's heading there.
        """
        q = np.atleast_2d(np.asarray(xy, dtype=np.float64))
        best = np.full(len(q), np.inf)
        out_s, out_lat = np.zeros(len(q)), np.zeros(len(q))
        # Chunked over segments so memory stays small for long lines and many query points.
        for lo in range(0, len(self._seg_len), 512):
            a, d, ln = self.points[:-1][lo:lo + 512], self._seg_dir[lo:lo + 512], self._seg_len[lo:lo + 512]
            rel = q[:, None, :] - a[None]
            t = np.clip(np.einsum("mkj,kj->mk", rel, d), 0.0, ln[None])
            foot = a[None] + t[..., None] * d[None]
            dist2 = np.sum((q[:, None, :] - foot) ** 2, -1)
            k = np.argmin(dist2, 1)
            rows = np.arange(len(q))
            better = dist2[rows, k] < best
            best = np.where(better, dist2[rows, k], best)
            cross = d[k, 0] * rel[rows, k, 1] - d[k, 1] * rel[rows, k, 0]
            out_s = np.where(better, self.s[lo + k] + t[rows, k], out_s)
            out_lat = np.where(better, np.sign(cross) * np.sqrt(dist2[rows, k]), out_lat)
        out_h = np.interp(out_s, self.s, self.heading)  # as at(): smooth along the line, not per segment
        if np.ndim(xy) == 1:
            return out_s[0], out_lat[0], out_h[0]
        return out_s, out_lat, out_h

    def offset(self, lateral: float) -> RoadPolyline:
        """The parallel line ``lateral`` m to the left (negative = right)."""
        normal = np.stack([-np.sin(self.heading), np.cos(self.heading)], -1)
        return RoadPolyline(self.points + lateral * normal)

    def reversed(self) -> RoadPolyline:
        """The same line traversed the other way."""
        return RoadPolyline(self.points[::-1].copy())


def curvature_profile(road: str, s: np.ndarray) -> np.ndarray:
    """Curvature (1/m) along arc length ``s`` of road ``road`` (two distinct winding roads, and a straight one)."""
    if road == "straight":
        return np.zeros_like(s)
    if road == "1":
        # Long sweeping bends, radius >= ~55 m: a country road.
        return 0.011 * np.sin(2 * np.pi * s / 310.0) + 0.006 * np.sin(2 * np.pi * s / 123.0 + 1.0)
    if road == "2":
        # Straights broken by tighter bends (radius ~45 m) alternating left and right.
        phase = 2 * np.pi * s / 420.0
        return 0.022 * np.sign(np.sin(phase)) * np.clip(np.abs(np.sin(phase)) * 2.2 - 1.2, 0.0, None) ** 0.7
    raise ValueError(f"unknown road {road!r}; choose one of {', '.join(ROADS)}")


def road_centerline(road: str, length: float = ROAD_LENGTH, ds: float = 1.0) -> RoadPolyline:
    """Integrate the road's curvature profile from the origin heading +x, sampled every ``ds`` m."""
    n = int(math.ceil(length / ds)) + 1
    s = np.arange(n) * ds
    kappa = curvature_profile(road, s)
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
    mid = heading[:-1] + 0.5 * np.diff(heading)
    xy = np.zeros((n, 2))
    xy[1:, 0] = np.cumsum(np.cos(mid) * ds)
    xy[1:, 1] = np.cumsum(np.sin(mid) * ds)
    return RoadPolyline(xy)


def place_objects(line: RoadPolyline, road: str) -> list[dict]:
    """Roadside objects beside ``line``: reflector posts, lamp poles, trees and buildings, seeded by the road.

    Each object is a dict ``{"kind", "x", "y", "yaw", "size": [sx, sy, sz], "variant"}`` (metres; ``size`` is
    width, depth, height). Objects keep clear of the whole road, not only of the stretch they were placed by.
    """
    rng = np.random.default_rng({"1": 101, "2": 202, "straight": 303}[road])
    edge = LANE_WIDTH + VERGE_WIDTH
    objs: list[dict] = []
    specs = [  # kind, mean spacing m, lateral range beyond the road edge, size (w, d, h) ranges
        ("post", 25.0, (0.6, 0.8), ((0.12, 0.12), (0.12, 0.12), (1.0, 1.0))),
        ("pole", 45.0, (1.5, 2.5), ((0.25, 0.25), (0.25, 0.25), (7.0, 8.0))),
        ("tree", 14.0, (4.0, 20.0), ((3.0, 6.0), (3.0, 6.0), (6.0, 12.0))),
        ("building", 70.0, (14.0, 35.0), ((8.0, 20.0), (8.0, 16.0), (5.0, 14.0))),
    ]
    for kind, spacing, (lo, hi), size_rng in specs:
        for side in (-1.0, 1.0):
            s = float(rng.uniform(0, spacing))
            while s < line.length:
                size = [float(rng.uniform(*r)) for r in size_rng]
                lateral = side * (edge + rng.uniform(lo, hi) + 0.5 * max(size[0], size[1]))
                xy, heading = line.at(s)
                pos = xy + lateral * np.array([-math.sin(heading), math.cos(heading)])
                objs.append({"kind": kind, "x": float(pos[0]), "y": float(pos[1]),
                             "yaw": float(heading + (rng.uniform(-0.3, 0.3) if kind == "building" else 0.0)),
                             "size": size, "variant": int(rng.integers(0, 4))})
                s += float(spacing * rng.uniform(0.6, 1.4)) if kind != "post" else spacing
    return _clear_of_road(objs, line, edge)


def _clear_of_road(objs: list[dict], line: RoadPolyline, edge: float) -> list[dict]:
    if not objs:
        return objs
    xy = np.array([[o["x"], o["y"]] for o in objs])
    _, lateral, _ = line.project(xy)
    radius = np.array([0.5 * math.hypot(o["size"][0], o["size"][1]) for o in objs])
    keep = np.abs(lateral) - radius > edge + 0.4
    return [o for o, k in zip(objs, keep, strict=True) if k]


"""The former name, kept only until ``world``, ``driver``, ``meshes`` and ``scene`` import :class:`RoadPolyline`."""
