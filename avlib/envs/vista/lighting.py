"""Lighting presets and the camera's view of the sky: sky gradient, sun disc, haze and low-sun glare.

PyBullet's TinyRenderer shades the geometry with one directional light; everything atmospheric is added
here, per frame, with numpy on the renderer's colour, depth and segmentation buffers: the sky where no
geometry was drawn, distance haze, and for a sun near the view veiling glare and bloom that wash out
contrast (the paper's hard 5:46 PM trace, driven into a low sun).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class Lighting:
    """One lighting preset. Colours are RGB 0-255; angles in degrees."""

    name: str
    sun_elevation: float
    sun_azimuth_rel: float
    """Sun azimuth relative to the drive's mean heading (0 = straight ahead, 90 = left)."""
    sky_zenith: tuple[float, float, float]
    sky_horizon: tuple[float, float, float]
    light_color: tuple[float, float, float]
    ambient: float
    diffuse: float
    haze_color: tuple[float, float, float]
    haze_distance: float
    """m at which haze covers 63% of a surface's colour."""
    contrast: float = 1.0
    exposure: float = 1.0
    sun_disc: float = 0.0
    """Brightness of the visible sun disc (0 = hidden by cloud)."""
    glare: float = 0.0
    """Strength of veiling glare and bloom around the sun."""
    glare_color: tuple[float, float, float] = (255.0, 200.0, 140.0)

    def to_dict(self) -> dict:
        """Plain data for ``avlib_world.json``."""
        return asdict(self)


PRESETS: dict[str, Lighting] = {
    "noon": Lighting("noon", 62.0, 150.0, (70, 125, 210), (175, 200, 230), (1.0, 0.98, 0.93), 0.55, 0.55,
                     (190, 205, 225), 1400.0, sun_disc=1.0),
    "morning": Lighting("morning", 22.0, 70.0, (95, 140, 205), (215, 210, 200), (1.0, 0.9, 0.78), 0.5, 0.55,
                        (210, 205, 200), 700.0, contrast=0.95, sun_disc=1.0, glare=0.15),
    "overcast": Lighting("overcast", 45.0, 30.0, (150, 155, 165), (200, 202, 205), (0.9, 0.92, 0.95), 0.78, 0.22,
                         (195, 198, 202), 450.0, contrast=0.85, exposure=0.95),
    "dusk_glare": Lighting("dusk_glare", 4.5, 0.0, (60, 80, 130), (255, 170, 95), (1.0, 0.7, 0.45), 0.32, 0.45,
                           (235, 160, 110), 420.0, contrast=0.7, exposure=1.05, sun_disc=1.0, glare=1.0),
}
"""The presets ``avlib traces synth --lighting`` accepts."""


def preset(name: str) -> Lighting:
    """The preset called ``name``; a ValueError lists the choices otherwise."""
    if name not in PRESETS:
        raise ValueError(f"unknown lighting {name!r}; choose one of {', '.join(PRESETS)}")
    return PRESETS[name]


def from_dict(data: dict) -> Lighting:
    """Inverse of :meth:`Lighting.to_dict`."""
    return Lighting(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


def sun_vector(light: Lighting, sun_azimuth: float) -> np.ndarray:
    """Unit vector towards the sun, world frame (z up); ``sun_azimuth`` in radians, CCW from +x."""
    el = math.radians(light.sun_elevation)
    return np.array([math.cos(el) * math.cos(sun_azimuth), math.cos(el) * math.sin(sun_azimuth), math.sin(el)])


class Atmosphere:
    """Per-camera precomputation (one ray per pixel) and the per-frame sky/haze/glare compositing."""

    def __init__(self, light: Lighting, K: np.ndarray, size: tuple[int, int], pitch: float, near: float,
                 far: float, ground=None) -> None:
        h, w = size
        self.light, self.near, self.far = light, near, far
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        # Rays in a level camera frame: x forward, y left, z up, then pitched down by `pitch`.
        fwd, left, up = np.ones_like(u), -(u - K[0, 2]) / K[0, 0], -(v - K[1, 2]) / K[1, 1]
        c, s = math.cos(pitch), math.sin(pitch)
        rays = np.stack([fwd * c + up * s, left, up * c - fwd * s], -1)
        self.rays = (rays / np.linalg.norm(rays, axis=-1, keepdims=True)).astype(np.float32)
        self.sky_base = self._gradient(self.rays[..., 2]).astype(np.float32)
        self._haze_img = np.ascontiguousarray(np.broadcast_to(np.array(light.haze_color, np.float32), (h, w, 3)))
        self._coarse_size = (max(w // 4, 1), max(h // 4, 1))
        self._coarse_rays = np.ascontiguousarray(self.rays[2::4, 2::4][: self._coarse_size[1], : self._coarse_size[0]])
        self._cos_disc = math.cos(math.radians(1.6))
        self.ground = ground(self.rays) if ground is not None else None
        """A :class:`avlib.envs.vista.ground.GroundPainter` built from these rays (``ground(rays)``), or None."""

    def _gradient(self, elevation_sin: np.ndarray) -> np.ndarray:
        t = np.clip(elevation_sin, 0.0, 1.0)[..., None] ** 0.45
        zen, hor = np.array(self.light.sky_zenith, np.float32), np.array(self.light.sky_horizon, np.float32)
        return hor + (zen - hor) * t

    def composite(self, rgb: np.ndarray, depth: np.ndarray, sky_mask: np.ndarray, sun_cam: np.ndarray,
                  pose_xyh: np.ndarray | None = None) -> np.ndarray:
        """The final uint8 frame from the renderer's buffers.

        Args:
            rgb: (h, w, 3) rendered colours. depth: (h, w) OpenGL depth buffer. sky_mask: (h, w) bool, no geometry.
            sun_cam: unit vector to the sun in the level camera frame (x forward, y left, z up).
            pose_xyh: camera pose, needed to paint the ground field (when this atmosphere has one).
        """
        import cv2

        light = self.light
        # Distance haze (aerial perspective) from the linearized depth buffer: keep = exp(-distance / haze_distance),
        # distance = near * far / (far - depth * (far - near)). OpenCV's fused kernels run ~2.5x faster than numpy here.
        den = depth * np.float32(-(self.far - self.near))
        den += np.float32(self.far)
        np.maximum(den, np.float32(1e-6), out=den)
        keep = cv2.exp(cv2.divide(np.float32(-self.near * self.far / light.haze_distance), den))
        img = cv2.blendLinear(rgb.astype(np.float32), self._haze_img, keep, 1.0 - keep)
        if self.ground is not None and pose_xyh is not None:
            sky_mask = self.ground.paint(img, sky_mask, pose_xyh)
        cv2.copyTo(self.sky_base, sky_mask.view(np.uint8), img)
        sun = sun_cam.astype(np.float32)
        if sun[0] > -0.2 and (light.sun_disc > 0 or light.glare > 0):
            # The sun's light varies smoothly except at the disc: evaluate it on a 4x coarser grid, then upsample.
            add = self._sun_light(sun, cv2.resize(sky_mask.astype(np.float32), self._coarse_size,
                                                  interpolation=cv2.INTER_AREA))
            img += cv2.resize(add, (img.shape[1], img.shape[0]), interpolation=cv2.INTER_LINEAR)
            if light.sun_disc > 0:
                self._draw_disc(img, sun, sky_mask)
        gain = light.exposure * light.contrast
        offset = (1.0 - light.contrast) * light.exposure * float(np.mean(cv2.mean(img)[:3]))
        return cv2.convertScaleAbs(img, alpha=gain, beta=offset)

    def _draw_disc(self, img: np.ndarray, sun: np.ndarray, sky_mask: np.ndarray) -> None:
        """Add the sharp sun disc, computed only in a window around the pixel nearest the sun."""
        cos_coarse = self._coarse_rays @ sun
        k = int(np.argmax(cos_coarse))
        if cos_coarse.reshape(-1)[k] < math.cos(math.radians(6.0)):
            return
        h, w = sky_mask.shape
        i, j = divmod(k, self._coarse_size[0])
        i, j = 2 + 4 * i, 2 + 4 * j
        r = 40
        win = (slice(max(i - r, 0), min(i + r, h)), slice(max(j - r, 0), min(j + r, w)))
        cos_sun = self.rays[win] @ sun
        disc = np.clip((cos_sun - self._cos_disc) / (1.0 - self._cos_disc) * 4.0, 0.0, 1.0) * sky_mask[win]
        img[win] += (disc * 255.0 * self.light.sun_disc)[..., None]

    def _sun_light(self, sun: np.ndarray, sky_coarse: np.ndarray) -> np.ndarray:
        """Sun halo (sky only) plus veiling glare and bloom (over everything), on the coarse grid, RGB float."""
        light = self.light
        cos_sun = np.clip(self._coarse_rays @ sun, -1.0, 1.0)
        out = np.zeros((*cos_sun.shape, 3), np.float32)
        if light.sun_disc > 0:
            halo = np.exp((cos_sun - 1.0) * 60.0) * (90.0 * light.sun_disc) * sky_coarse
            out += halo[..., None] * np.array([1.0, 0.95, 0.85], np.float32)
        if light.glare > 0:
            angle = np.arccos(cos_sun)
            spread = 1.0 / (1.0 + (angle / 0.08) ** 2) + 0.35 * np.exp(-angle / 0.5)
            # A sun hidden behind a tree or building glares less: look up the sky mask at the sun's direction.
            k = int(np.argmax(cos_sun))
            visible = float(sky_coarse.reshape(-1)[k]) if cos_sun.reshape(-1)[k] > math.cos(0.05) else 0.7
            gain = light.glare * (0.4 + 0.6 * visible) * max(0.0, float(cos_sun.max()) * 1.25 - 0.25)
            out += (spread * gain)[..., None] * (np.array(light.glare_color, np.float32) * 1.4)
        return out
