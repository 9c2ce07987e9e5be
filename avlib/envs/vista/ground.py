"""The open field beyond the road: the ground plane z = 0, painted per pixel with numpy.

The field is flat and featureless but for its texture, and it fills most of the lower half of every
frame. Drawing it as one more TinyRenderer mesh cost a third of the render time; here it is painted
into the pixels the renderer left empty below the horizon, with the same shading TinyRenderer applies
(albedo x (ambient + diffuse x max(0, n.l) x light colour)), so it costs a few milliseconds. The
ray-plane intersection is fixed per camera (flat ground, no roll), so only a rotation and a texture
lookup remain per frame. The field lies exactly on z = 0, the plane VISTA's FIXED_PLANE model assumes.
"""

from __future__ import annotations

import math

import numpy as np


class GroundPainter:
    """Paints a tiled texture on the plane z = 0 for one camera (fixed height, pitch and intrinsics, no roll).

    Args:
        rays: (h, w, 3) unit rays per pixel in the level camera frame (x forward, y left, z up).
        height_m: camera height above the plane.
        texture: (H, W, 3) uint8 RGB, H and W powers of two, repeating every ``tile_m`` metres in x and y.
        shade: (3,) shading factor per channel.
        haze_color, haze_distance: aerial perspective, as for the rendered geometry.
    """

    def __init__(self, rays: np.ndarray, height_m: float, texture: np.ndarray, tile_m: float, shade: np.ndarray,
                 haze_color: tuple[float, float, float], haze_distance: float) -> None:
        th, tw = texture.shape[:2]
        if th & (th - 1) or tw & (tw - 1):
            raise ValueError(f"ground texture {th}x{tw}: sides must be powers of two")
        # Without roll a ray's elevation depends on its row only, so the ground is the block of rows below row0.
        below_rows = np.flatnonzero(rays[:, :, 2].max(axis=1) < -1e-6)
        self.row0 = int(below_rows[0]) if below_rows.size else rays.shape[0]
        r = rays[self.row0:].astype(np.float64)
        dist = height_m / -r[..., 2]  # unit rays: t is the distance to the ground point
        self.tex_scale = np.array([tw, th]) / float(tile_m)
        self.dx, self.dy = (dist * r[..., 0]).astype(np.float32), (dist * r[..., 1]).astype(np.float32)
        keep = np.exp(-dist / haze_distance)[..., None]
        # Texture detail fades with distance: a texel smaller than a pixel would only sparkle (there are no mipmaps).
        detail = np.exp(-dist / 35.0)[..., None]
        self.texture = texture.astype(np.float32) * np.asarray(shade, np.float32)
        mean = self.texture.reshape(-1, 3).mean(0)
        self.texture -= mean
        # colour = (mean + detail * (texel - mean)) hazed, folded into base + gain * texel'.
        self.base = (mean * keep + np.asarray(haze_color, np.float32) * (1.0 - keep)).astype(np.float32)
        self.gain = (detail * keep).astype(np.float32)
        self.mask = (tw - 1, th - 1)

    def paint(self, img: np.ndarray, empty: np.ndarray, pose_xyh: np.ndarray) -> np.ndarray:
        """Fill the empty pixels below the horizon of ``img`` ((h, w, 3) float32, in place).

        Returns:
            The pixels still empty (the sky).
        """
        import cv2

        x, y, yaw = (float(v) for v in pose_xyh)
        c, s = math.cos(yaw), math.sin(yaw)
        sx, sy = (float(v) for v in self.tex_scale)
        tw, th = self.mask[0] + 1, self.mask[1] + 1
        # Texel coordinates (the world offset reduced modulo one tile keeps float32 exact enough); the lookup
        # wraps around the tile.
        gx = (c * sx) * self.dx - (s * sx) * self.dy + np.float32((x * sx) % tw)
        gy = (s * sy) * self.dx + (c * sy) * self.dy + np.float32((y * sy) % th)
        color = cv2.remap(self.texture, gx, gy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_WRAP)
        color *= self.gain
        color += self.base
        cv2.copyTo(color, empty[self.row0:].view(np.uint8), img[self.row0:])
        sky = empty.copy()
        sky[self.row0:] = False
        return sky
