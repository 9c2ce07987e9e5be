"""The windows of the full camera frame an observation shows: the CNN's ROI crop, the ViT's square, the whole frame,
and the observation kinds built on them (:data:`OBSERVATIONS`).

A :class:`Region` is folded into the view synthesis' homographies (:mod:`avlib.envs.vista.synthesis`), so only the
pixels an observation needs are computed, at the observation's size.
"""

from __future__ import annotations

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


OBSERVATIONS = ("cnn", "vit", "crop_resized")
"""The observation kinds: ``cnn`` the 70x310 ROI crop (:func:`cnn_region`), ``vit`` the 144x144 square
(:func:`vit_region`), ``crop_resized`` the 70x310 crop resized to :data:`RESIZED_SHAPE` without keeping its aspect,
the authors' ViT input (DRIVE-Sim 19f694e ``vista_nautilus/helper.py`` ``grab_and_preprocess_obs``:
``cv2.resize(crop, (144, 144))``, bilinear)."""
RESIZED_SHAPE = (144, 144)
"""(rows, columns) of the ``crop_resized`` observation."""


def observation_region(camera: CameraParams, obs: str) -> Region:
    """The window observation kind ``obs`` renders: the square for ``vit``, the ROI crop otherwise."""
    return vit_region(camera) if obs == "vit" else cnn_region(camera)


def observation_shape(region: Region, obs: str) -> tuple[int, int]:
    """(rows, columns) of observation kind ``obs`` rendered through ``region``."""
    return RESIZED_SHAPE if obs == "crop_resized" else region.shape


def finish_observation(image: np.ndarray, obs: str) -> np.ndarray:
    """The observation of kind ``obs`` from its rendered ``region`` (``crop_resized``: resized bilinearly)."""
    if obs != "crop_resized":
        return image
    import cv2

    return cv2.resize(image, (RESIZED_SHAPE[1], RESIZED_SHAPE[0]), interpolation=cv2.INTER_LINEAR)
