"""The road texture of a generated track, drawn with OpenCV: asphalt, white edge lines, dashed centre line, verge."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from avlib.envs.racecar.track import TrackCenterline

ASPHALT = (78, 78, 82)
VERGE = (62, 120, 58)
EDGE_LINE = (235, 235, 235)
CENTRE_LINE = (235, 200, 40)
"""Colours in RGB."""


@dataclass(frozen=True)
class GroundTexture:
    """An RGB image laid on the floor: its bottom-left corner at ``(x0, y0)`` metres, ``m_per_px`` metres per pixel.

    Row 0 of ``image`` is the far (max y) edge, as in Racecar-Gym's grid maps.
    """

    image: np.ndarray
    x0: float
    y0: float
    m_per_px: float

    @cached_property
    def rgba(self) -> np.ndarray:
        """The image with an opaque alpha channel: OpenCV warps 4-channel images about twice as fast as 3-channel."""
        return np.dstack([self.image, np.full(self.image.shape[:2], 255, np.uint8)])

    @property
    def width(self) -> float:
        """Extent along x in metres."""
        return self.image.shape[1] * self.m_per_px

    @property
    def height(self) -> float:
        """Extent along y in metres."""
        return self.image.shape[0] * self.m_per_px

    def pixel_from_world(self) -> np.ndarray:
        """3x3 homogeneous map from world (x, y, 1) to texture pixel (col, row, 1), pixel centres at integers."""
        k = 1.0 / self.m_per_px
        return np.array([[k, 0.0, -self.x0 * k - 0.5], [0.0, -k, self.image.shape[0] + self.y0 * k - 0.5], [0.0, 0.0, 1.0]])


def draw_ground(line: TrackCenterline, extent_margin: float, seed: int, max_px: int = 2048,
                edge_line_m: float = 0.08, centre_line_m: float = 0.06, dash_m: float = 0.6) -> GroundTexture:
    """Draw the ground texture around ``line``: road of +-half_width, edge lines, a dashed centre line, grass.

    Args:
        line: the track's centre line.
        extent_margin: metres of verge around the track's bounding box.
        seed: seed of the asphalt/grass grain, so a track always looks the same.
        max_px: longest side of the texture; the metres-per-pixel follow from it.
        edge_line_m, centre_line_m: line widths; dash_m: centre-line dash length (and gap).
    """
    import cv2

    lo = line.xy.min(axis=0) - extent_margin
    hi = line.xy.max(axis=0) + extent_margin
    width, height = hi - lo
    m_per_px = max(width, height) / max_px
    w_px, h_px = int(np.ceil(width / m_per_px)), int(np.ceil(height / m_per_px))

    def to_px(xy: np.ndarray) -> np.ndarray:
        # Fixed-point coordinates (shift=4) keep thin lines smooth at any scale.
        cols = (xy[:, 0] - lo[0]) / m_per_px - 0.5
        rows = h_px - (xy[:, 1] - lo[1]) / m_per_px - 0.5
        return np.round(np.column_stack([cols, rows]) * 16).astype(np.int32)

    rng = np.random.default_rng(seed)
    grain = rng.normal(0.0, 6.0, size=(h_px, w_px, 1)).astype(np.float32)
    img = np.empty((h_px, w_px, 3), np.float32)
    img[:] = VERGE
    left, right = line.offset(line.half_width), line.offset(-line.half_width)
    # The two road edges filled separately and XOR-ed leave the band between them: the road surface.
    ring = cv2.fillPoly(np.zeros((h_px, w_px), np.uint8), [to_px(left)], 1, shift=4)
    ring ^= cv2.fillPoly(np.zeros_like(ring), [to_px(right)], 1, shift=4)
    img[ring.astype(bool)] = ASPHALT
    img += grain
    out = np.clip(img, 0, 255).astype(np.uint8)
    edge_px = max(1, int(round(edge_line_m / m_per_px)))
    for side in (line.offset(line.half_width - edge_line_m), line.offset(-line.half_width + edge_line_m)):
        cv2.polylines(out, [to_px(side)], True, EDGE_LINE, edge_px, cv2.LINE_AA, shift=4)
    dash = (line.s // dash_m).astype(int) % 2 == 0
    starts = np.flatnonzero(dash & ~np.roll(dash, 1))
    ends = np.flatnonzero(dash & ~np.roll(dash, -1))
    centre = to_px(line.xy)
    # Pair each dash start with the first end after it; a dash wrapping past point 0 is simply left out.
    paired = np.searchsorted(ends, starts)
    dashes = [centre[a:ends[k] + 1] for a, k in zip(starts, paired, strict=True) if k < len(ends) and ends[k] > a]
    cv2.polylines(out, dashes, False, CENTRE_LINE, max(1, int(round(centre_line_m / m_per_px))), cv2.LINE_AA, shift=4)
    return GroundTexture(out, float(lo[0]), float(lo[1]), float(m_per_px))


def draw_map_ground(drivable: np.ndarray, line: TrackCenterline, resolution: float, origin: tuple[float, float],
                    edge_line_m: float = 0.08, centre_line_m: float = 0.06, dash_m: float = 0.6) -> GroundTexture:
    """Ground texture of a Racecar-Gym scene: asphalt on the drivable grid, edge lines along its border, dashes.

    The texture is the grid itself (one texel per map cell), so it lines up with the walls the map was made from.
    """
    import cv2

    h = drivable.shape[0]
    img = np.empty((*drivable.shape, 3), np.uint8)
    img[:] = VERGE
    img[drivable] = ASPHALT
    edge_px = max(1, int(round(edge_line_m / resolution)))
    inside = drivable.astype(np.uint8)
    border = inside - cv2.erode(inside, np.ones((2 * edge_px + 1,) * 2, np.uint8))
    img[border.astype(bool)] = EDGE_LINE
    centre = np.column_stack([(line.xy[:, 0] - origin[0]) / resolution - 0.5,
                              h - (line.xy[:, 1] - origin[1]) / resolution - 0.5])
    dash = (line.s // dash_m).astype(int) % 2 == 0
    pts = np.round(centre * 16).astype(np.int32)
    segs = [pts[i:i + 2] for i in np.flatnonzero(dash[:-1] & dash[1:])]
    cv2.polylines(img, segs, False, CENTRE_LINE, max(1, int(round(centre_line_m / resolution))), cv2.LINE_AA, shift=4)
    return GroundTexture(img, float(origin[0]), float(origin[1]), float(resolution))
