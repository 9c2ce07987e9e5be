"""Pinhole RGB cameras: the on-board camera and the chase camera, rendered by PyBullet's CPU renderer.

Why the ground is drawn separately: on a CPU, PyBullet's TinyRenderer spends most of a frame shading the textured
floor (about 2 ms of 3 at 128x128). The floor is a plane, and a pinhole camera sees a plane through an exact
homography, so :class:`PinholeCamera` warps the ground texture with OpenCV (bilinear, 0.1-0.2 ms) and lets PyBullet
render everything standing on the floor (walls; the car for the chase view). PyBullet's pixels win wherever it drew
something (depth < 1): nothing can stand below the floor, so that is an exact occlusion test.
``ground="pybullet"`` renders the textured floor in PyBullet instead (same geometry, nearest-texel look, slower).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np

from avlib.envs.racecar.texture import VERGE, GroundTexture


class PinholeCamera:
    """A camera of ``width`` x ``height`` pixels with vertical field of view ``fov_deg``.

    Args:
        width, height: image size in pixels.
        fov_deg: vertical field of view (PyBullet's convention).
        near, far: clipping distances in metres.
        ground: ``"homography"`` (fast, see module doc) or ``"pybullet"``.
    """

    def __init__(self, width: int, height: int, fov_deg: float, near: float = 0.01, far: float = 100.0,
                 ground: Literal["homography", "pybullet"] = "homography") -> None:
        self.width, self.height = int(width), int(height)
        self.fov_deg, self.near, self.far = float(fov_deg), float(near), float(far)
        self.ground = ground
        self.focal_px = 0.5 * self.height / np.tan(np.radians(fov_deg) / 2)
        cols, rows = np.meshgrid(np.arange(self.width, dtype=np.float32), np.arange(self.height, dtype=np.float32))
        self._cols, self._rows = cols, rows
        self._proj: list | None = None

    def _pixel_rays(self, forward: np.ndarray, up: np.ndarray) -> np.ndarray:
        """3x3 M with world ray direction = M @ (col, row, 1), for pixel centres (col + 0.5, row + 0.5)."""
        right = np.cross(forward, up)
        down = -up
        f = self.focal_px
        return np.column_stack([right / f, down / f,
                                forward + right * (0.5 - self.width / 2) / f + down * (0.5 - self.height / 2) / f])

    def ground_image(self, tex: GroundTexture, eye: np.ndarray, forward: np.ndarray,
                     up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The floor (z = 0) as this camera sees it, uint8 (H, W, 4) with alpha 255, and the (H, W) sky mask."""
        import cv2

        rays = self._pixel_rays(forward, up)
        # Ray (col, row) meets z = 0 at eye - eye_z / d_z * d; in homogeneous form that is A @ d (see module doc).
        lift = np.array([[-eye[2], 0.0, eye[0]], [0.0, -eye[2], eye[1]], [0.0, 0.0, 1.0]])
        homography = tex.pixel_from_world() @ lift @ rays
        border = (*(int(c) for c in VERGE), 255)
        img = cv2.warpPerspective(tex.rgba, homography, (self.width, self.height),
                                  flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_CONSTANT,
                                  borderValue=border)
        # Rays that do not point down never meet the floor (the homography maps them behind the camera).
        sky = rays[2, 0] * self._cols + rays[2, 1] * self._rows + rays[2, 2] > -1e-9
        return img, sky

    def render(self, client: Any, eye: np.ndarray, forward: np.ndarray, up: np.ndarray,
               tex: GroundTexture | None) -> np.ndarray:
        """Render an RGB frame, uint8 (H, W, 3), looking along ``forward`` with ``up`` towards the top of the image.

        With ``ground="homography"`` the floor body must be invisible in PyBullet (alpha 0) and ``tex`` given.
        """
        from avlib.envs.bullet import pybullet as p

        if self._proj is None:
            self._proj = client.computeProjectionMatrixFOV(self.fov_deg, self.width / self.height, self.near, self.far)
        view = client.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), up.tolist())
        _, _, rgba, depth, _ = client.getCameraImage(self.width, self.height, view, self._proj, shadow=0,
                                                     renderer=p.ER_TINY_RENDERER, flags=p.ER_NO_SEGMENTATION_MASK)
        rgb = np.asarray(rgba, np.uint8).reshape(self.height, self.width, 4)[:, :, :3]
        if self.ground == "pybullet" or tex is None:
            return np.ascontiguousarray(rgb)
        ground, sky = self.ground_image(tex, eye, forward, up)
        # Where PyBullet drew nothing its pixel is the clear colour, which is also the sky colour.
        keep = (np.asarray(depth).reshape(self.height, self.width) < 1.0) | sky
        return np.where(keep[:, :, None], rgb, ground[:, :, :3])


def look_basis(forward: np.ndarray, up: np.ndarray, pitch_down_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward and up unit vectors of a camera tilted down by ``pitch_down_deg`` from a (forward, up) frame."""
    a = np.radians(pitch_down_deg)
    f = np.cos(a) * forward - np.sin(a) * up
    u = np.sin(a) * forward + np.cos(a) * up
    return f / np.linalg.norm(f), u / np.linalg.norm(u)
