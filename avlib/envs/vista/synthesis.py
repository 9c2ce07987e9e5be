"""FIXED_PLANE novel-view synthesis (VISTA's only implemented depth mode), as two homographies.

VISTA meshes every pixel of the recorded frame onto a ground plane (rays that miss it onto a far plane at
1000 m) and renders that mesh from the ego camera. For a scene made of one plane that is exactly a
homography per plane: ``H = K (R + t n^T / d) K^-1`` for pixels below the horizon (``n, d`` the ground
plane in camera axes) and the rotation-only ``K R K^-1`` for the sky (the far plane's parallax at 1000 m is
below a hundredth of a pixel). Pixels that map outside the recorded frame (disocclusions) stay black.

Only the pixels an observation needs are computed: a :class:`Region` (an axis-aligned window of the full
frame, optionally scaled) is folded into the homography and ``cv2.warpPerspective`` writes straight into
an image of the region's size. Camera axes here are OpenCV's (x right, y down, z forward); the car frame
is (forward, left, up) with the camera ``height_m`` above the car's reference point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from avlib.envs.vista.camera import CameraParams


@dataclass(frozen=True)
class Region:
    """A window of the full frame rendered at ``shape``: region pixel ``(u, v)`` samples full-frame pixel
    ``(x0 - 0.5 + scale * (u + 0.5), y0 - 0.5 + scale * (v + 0.5))`` (pixel centres aligned)."""

    x0: float
    y0: float
    width: int
    height: int
    scale: float = 1.0

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns) of the rendered region."""
        return self.height, self.width

    @property
    def to_full(self) -> np.ndarray:
        """3x3 matrix taking region pixel coordinates to full-frame pixel coordinates."""
        s = self.scale
        return np.array([[s, 0.0, self.x0 - 0.5 + 0.5 * s], [0.0, s, self.y0 - 0.5 + 0.5 * s], [0.0, 0.0, 1.0]])

    def from_full(self, uv: np.ndarray) -> np.ndarray:
        """Full-frame pixel coordinates (..., 2) to region pixel coordinates."""
        return np.stack([(uv[..., 0] - self.x0 + 0.5) / self.scale - 0.5, (uv[..., 1] - self.y0 + 0.5) / self.scale - 0.5], -1)


def cnn_region(camera: CameraParams, shape: tuple[int, int] = (70, 310), trim: int = 10) -> Region:
    """VISTA's ROI with ``trim`` rows cut at top and bottom, rendered at ``shape`` (the paper's CNN input).

    At 400x640 the ROI is 90x310, so this is exactly rows 190..260, columns 176..486 at scale 1. For a
    calibration whose rounded ROI differs slightly, the window keeps the ROI's top-left corner and width and
    is resampled to ``shape`` (square pixels), so every trace gives the same observation shape.
    """
    i1, j1, i2, j2 = camera.roi
    scale = (j2 - j1) / shape[1]
    return Region(x0=j1, y0=i1 + trim * scale, width=shape[1], height=shape[0], scale=scale)


def vit_region(camera: CameraParams, size: int = 144) -> Region:
    """A square window as wide as VISTA's ROI, centred on the ROI, rendered directly at ``size x size``.

    The square (310x310 full-frame pixels at 400x640) keeps the ROI's field of view across and adds the
    horizon and sky above it; it is shifted to stay inside the frame. The 310/144 downscale is folded into
    the homography, so no resize pass runs.
    """
    i1, j1, i2, j2 = camera.roi
    side = min(j2 - j1, camera.height, camera.width)
    y0 = min(max((i1 + i2 - side) / 2.0, 0.0), camera.height - side)
    x0 = min(max((j1 + j2 - side) / 2.0, 0.0), camera.width - side)
    return Region(x0=x0, y0=y0, width=size, height=size, scale=side / size)


def full_region(camera: CameraParams) -> Region:
    """The whole frame (for ``render()``)."""
    return Region(x0=0.0, y0=0.0, width=camera.width, height=camera.height)


class CameraModel:
    """The trace camera mounted on a car: projections and plane-induced homographies between poses.

    Args:
        camera: the calibration at the size views are synthesized at (VISTA's ``config['size']``).
        source: the calibration of the recorded frames, if they are stored at another size. The resize VISTA
            applies to the video (pixel centres aligned, as ``cv2.resize``) is folded into the homographies, so
            frames are sampled once, at their native resolution.
    """

    def __init__(self, camera: CameraParams, source: CameraParams | None = None) -> None:
        self.camera = camera
        self.K = camera.K
        self.K_inv = np.linalg.inv(self.K)
        source = source or camera
        sx, sy = source.width / camera.width, source.height / camera.height
        resize = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
        self.K_src = resize @ self.K
        """Synthesis-size camera pixels to recorded-frame pixels, after the camera's own projection."""
        self.height_m = camera.height_m
        self.pitch = camera.pitch
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        # Rows: camera x, y, z in car axes (forward, left, up); orthonormal.
        self.P = np.array([[0.0, -1.0, 0.0], [-s, 0.0, -c], [c, 0.0, -s]])
        self.normal = np.array([0.0, c, s])
        """World down in camera axes: ground points X satisfy normal . X = height_m."""
        self.horizon_row = camera.cy - camera.fy * math.tan(self.pitch)
        """Image row of the horizon (no roll, so the same row in every ego view)."""

    def homographies(self, relative: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """(ground, sky) homographies taking ego-view pixels to recorded-frame pixels.

        Args:
            relative: ``(lateral, longitudinal, yaw)`` of the ego in the recorded pose's frame.
        """
        lat, lon, yaw = relative
        c, s = math.cos(yaw), math.sin(yaw)
        rot_car = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        R = self.P @ rot_car @ self.P.T
        t = self.P @ np.array([lon, -lat, 0.0])
        sky = self.K_src @ R @ self.K_inv
        ground = self.K_src @ (R + np.outer(t, self.normal) / self.height_m) @ self.K_inv
        return ground, sky

    def world_to_camera(self, pose: tuple[float, float, float], points: np.ndarray) -> np.ndarray:
        """World points (n, 3) (x, y, z up) to camera axes of the car at ``pose`` (n, 3)."""
        x, y, h = pose
        c, s = math.cos(h), math.sin(h)
        dx, dy = points[:, 0] - x, points[:, 1] - y
        car = np.stack([c * dx + s * dy, -s * dx + c * dy, points[:, 2] - self.height_m], axis=1)
        return car @ self.P.T

    def world_projection(self, pose: tuple[float, float, float], region: Region | None = None) -> np.ndarray:
        """3x4 matrix taking homogeneous world points to homogeneous pixels of ``region`` (default: full frame).

        The third output coordinate is the camera depth (z), since the last rows of K and of the region map
        are (0, 0, 1).
        """
        x, y, h = pose
        c, s = math.cos(h), math.sin(h)
        car_from_world = np.array([[c, s, 0.0, -c * x - s * y], [-s, c, 0.0, s * x - c * y],
                                   [0.0, 0.0, 1.0, -self.height_m]])
        M = self.K @ self.P @ car_from_world
        if region is None:
            return M
        sc = region.scale
        region_from_full = np.array([[1.0 / sc, 0.0, (0.5 - region.x0) / sc - 0.5],
                                     [0.0, 1.0 / sc, (0.5 - region.y0) / sc - 0.5], [0.0, 0.0, 1.0]])
        return region_from_full @ M

    def project(self, cam: np.ndarray) -> np.ndarray:
        """Camera-axis points (n, 3) with z > 0 to full-frame pixel coordinates (n, 2)."""
        uvw = cam @ self.K.T
        return uvw[:, :2] / uvw[:, 2:3]


def synthesize(model: CameraModel, source: np.ndarray, relative: tuple[float, float, float], region: Region,
               out: np.ndarray | None = None) -> np.ndarray:
    """The ego view of ``region`` synthesized from the recorded ``source`` frame (uint8 HxWx3).

    Rows of the region above the horizon use the sky homography, the rest the ground homography; both are
    bilinear (``INTER_LINEAR``) with black outside the recorded frame.
    """
    import cv2

    if out is None:
        out = np.empty((region.height, region.width, 3), dtype=np.uint8)
    ground, sky = model.homographies(relative)
    to_full = region.to_full
    # First region row whose pixel centre lies strictly below the horizon.
    first_ground = (model.horizon_row - region.y0 + 0.5) / region.scale - 0.5
    split = min(max(math.floor(first_ground) + 1, 0), region.height)
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    for H, r0, r1 in ((sky, 0, split), (ground, split, region.height)):
        if r1 <= r0:
            continue
        shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, r0], [0.0, 0.0, 1.0]])
        cv2.warpPerspective(source, H @ to_full @ shift, (region.width, r1 - r0), dst=out[r0:r1], flags=flags,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
    return out
