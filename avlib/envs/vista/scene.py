"""The 3-D road world as a PyBullet scene, rendered on the CPU with TinyRenderer.

The scene is a handful of large meshes (the road strip with its verges, one mesh per roadside material),
so TinyRenderer's cost is its pixel fill, not thousands of bodies; the open field around the road is
painted afterwards (:mod:`avlib.envs.vista.ground`). Textures are drawn with OpenCV from
fixed seeds, so a world description rebuilds the identical scene anywhere.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from avlib.envs.vista import meshes
from avlib.envs.vista.roads import LANE_WIDTH, VERGE_WIDTH, RoadPolyline

NEAR, FAR = 0.3, 1500.0
"""Clip planes in m (the nearest ground the camera sees is ~1.2 m ahead)."""
GRASS_TILE_M = 6.0
"""m per repeat of the field's grass texture."""
ROAD_TEX_PERIOD = 18.0
"""m of road per repeat of the road texture (two 3 m dashes)."""


def _noise(rng: np.random.Generator, shape: tuple[int, int], blur: float, amp: float) -> np.ndarray:
    """Periodic Gaussian-filtered noise (unit std times ``amp``): textures tile without seams."""
    white = rng.normal(0.0, 1.0, shape)
    if blur > 1:
        fy, fx = np.fft.fftfreq(shape[0])[:, None], np.fft.rfftfreq(shape[1])[None, :]
        kernel = np.exp(-2.0 * (np.pi * blur) ** 2 * (fx**2 + fy**2))
        white = np.fft.irfft2(np.fft.rfft2(white) * kernel, s=shape)
        white /= max(float(white.std()), 1e-9)
    return (white * amp).astype(np.float32)


def road_texture(seed: int = 7) -> np.ndarray:
    """RGB texture of the road strip: rows run along the road (one ``ROAD_TEX_PERIOD``), columns across it."""
    import cv2

    rng = np.random.default_rng(seed)
    h, w = 512, 512
    half = LANE_WIDTH + VERGE_WIDTH
    x = (np.arange(w) + 0.5) / w * 2 * half - half  # metres across, 0 = centre line
    img = np.empty((h, w, 3), np.float32)
    asphalt = np.array([86, 86, 90], np.float32) + _noise(rng, (h, w), 1, 5)[..., None] + _noise(rng, (h, w), 12, 6)[..., None]
    gravel = np.array([150, 138, 118], np.float32) + _noise(rng, (h, w), 1, 14)[..., None]
    grass = np.array([88, 122, 60], np.float32) + _noise(rng, (h, w), 2, 12)[..., None] * np.array([0.6, 1.0, 0.5])
    ax = np.abs(x)[None, :, None]
    img[:] = np.where(ax <= LANE_WIDTH, asphalt, np.where(ax <= LANE_WIDTH + 1.6, gravel, grass))
    px_m = w / (2 * half)
    rows_m = h / ROAD_TEX_PERIOD
    white = (235, 235, 230)
    for edge in (-1, 1):  # solid edge lines, 0.15 m wide, inside the asphalt
        c = int(round((edge * (LANE_WIDTH - 0.15) + half) * px_m))
        cv2.rectangle(img, (c - int(0.075 * px_m), 0), (c + int(0.075 * px_m), h - 1), white, -1)
    c = int(round(half * px_m))
    for start in (0.0, 9.0):  # dashed centre line: 3 m on, 6 m off
        r0, r1 = int(start * rows_m), int((start + 3.0) * rows_m)
        cv2.rectangle(img, (c - int(0.075 * px_m), r0), (c + int(0.075 * px_m), r1 - 1), white, -1)
    # TinyRenderer maps texture v = 0 to the last image row: flip, so row 0 is arc length 0 (dashes at s mod 18 in
    # [0, 3) and [9, 12), as world.markings() documents).
    return np.ascontiguousarray(np.clip(img, 0, 255).astype(np.uint8)[::-1])


def grass_texture(seed: int = 11) -> np.ndarray:
    """Tileable-enough field texture for the ground plane."""
    rng = np.random.default_rng(seed)
    base = np.array([92, 128, 62], np.float32)
    fine = _noise(rng, (256, 256), 1, 10)[..., None] * np.array([0.7, 1.0, 0.6])
    img = base + fine + _noise(rng, (256, 256), 8, 14)[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)


def facade_texture(variant: int) -> np.ndarray:
    """A building wall with a window grid (one texture repeat = 3 m x 3 m)."""
    import cv2

    walls = [(178, 160, 140), (150, 152, 158), (196, 180, 150), (140, 110, 95)]
    img = np.empty((128, 128, 3), np.uint8)
    img[:] = walls[variant % 4]
    cv2.rectangle(img, (36, 34), (92, 96), (60, 70, 85), -1)
    cv2.rectangle(img, (36, 34), (92, 96), (230, 230, 225), 3)
    return img


def solid_texture(color: tuple[int, int, int], seed: int, amp: float = 10.0) -> np.ndarray:
    """A colour with mottling, so large surfaces (tree crowns, poles) are not flat."""
    rng = np.random.default_rng(seed)
    img = np.array(color, np.float32) + _noise(rng, (64, 64), 2, amp)[..., None]
    return np.clip(img, 0, 255).astype(np.uint8)


CROWNS = [(52, 98, 40), (70, 110, 45), (40, 84, 46), (84, 112, 52)]
ROOFS = [(90, 60, 55), (70, 70, 75), (110, 70, 60), (60, 60, 60)]


class Scene:
    """A PyBullet DIRECT client holding one world's meshes; :meth:`render` returns raw TinyRenderer buffers."""

    def __init__(self, line: RoadPolyline, objects: list[dict]) -> None:
        from avlib.envs.bullet import connect_direct, pybullet

        self._p = pybullet
        self.client = connect_direct()
        with tempfile.TemporaryDirectory(prefix="avlib-tex-") as tmp:
            self._tex_dir = Path(tmp)
            self._build(line, objects)

    def _texture(self, name: str, rgb: np.ndarray) -> int:
        import cv2

        path = self._tex_dir / f"{name}.png"
        cv2.imwrite(str(path), np.ascontiguousarray(rgb[:, :, ::-1]))
        return self._p.loadTexture(str(path), physicsClientId=self.client)

    def _add(self, mesh: meshes.Mesh, texture: int) -> None:
        if mesh.empty:
            return
        p = self._p
        shape = p.createVisualShape(p.GEOM_MESH, vertices=mesh.vertices.tolist(), indices=mesh.indices.tolist(),
                                    uvs=mesh.uvs.tolist(), normals=mesh.normals.tolist(), physicsClientId=self.client)
        body = p.createMultiBody(baseMass=0, baseVisualShapeIndex=shape, physicsClientId=self.client)
        p.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=[1, 1, 1, 1], physicsClientId=self.client)

    def _build(self, line: RoadPolyline, objects: list[dict]) -> None:
        # Creation order is drawing order: the road and the objects first, so most ground-plane pixels they
        # cover fail TinyRenderer's depth test early instead of being shaded and then overdrawn.
        self._add(meshes.road_strip(line, LANE_WIDTH + VERGE_WIDTH, ROAD_TEX_PERIOD), self._texture("road", road_texture()))
        textures = {
            "trunk": solid_texture((92, 70, 50), 1), "pole": solid_texture((150, 150, 155), 2, 4),
            "post": solid_texture((235, 235, 235), 3, 3), "post_band": solid_texture((230, 140, 30), 4, 3),
            **{f"crown{v}": solid_texture(c, 10 + v, 16) for v, c in enumerate(CROWNS)},
            **{f"facade{v}": facade_texture(v) for v in range(4)},
            **{f"roof{v}": solid_texture(c, 20 + v, 6) for v, c in enumerate(ROOFS)},
        }
        for name, mesh in meshes.roadside(objects).items():
            self._add(mesh, self._texture(name, textures[name]))
        # The open field is not a mesh: avlib.envs.vista.ground paints it into the empty pixels below the horizon.

    def render(self, pose_xyh: np.ndarray, K: np.ndarray, size: tuple[int, int], height_m: float, pitch: float,
               light_dir: np.ndarray, light_color: tuple[float, float, float], ambient: float,
               diffuse: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Render from a camera at ``pose_xyh`` = (x, y, heading), ``height_m`` up, pitched down by ``pitch``.

        Returns:
            ``(rgb (h, w, 3) uint8, depth (h, w) float32 OpenGL depth in [0, 1], sky (h, w) bool: nothing drawn)``.
        """
        p = self._p
        h, w = size
        x, y, yaw = (float(v) for v in pose_xyh)
        fwd = np.array([math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch), -math.sin(pitch)])
        up = np.array([math.cos(yaw) * math.sin(pitch), math.sin(yaw) * math.sin(pitch), math.cos(pitch)])
        eye = np.array([x, y, height_m])
        view = p.computeViewMatrix(eye.tolist(), (eye + fwd).tolist(), up.tolist(), physicsClientId=self.client)
        img = p.getCameraImage(w, h, view, projection_matrix(K, size), lightDirection=list(map(float, light_dir)),
                               lightColor=list(light_color), lightAmbientCoeff=ambient, lightDiffuseCoeff=diffuse,
                               lightSpecularCoeff=0.02, shadow=0, renderer=p.ER_TINY_RENDERER,
                               flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.client)
        rgb = np.asarray(img[2], np.uint8).reshape(h, w, 4)[..., :3]
        depth = np.asarray(img[3], np.float32).reshape(h, w)
        sky = depth >= 1.0  # nothing drawn: the depth buffer keeps its clear value
        return rgb, depth, sky

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if self.client is not None and self._p.isConnected(self.client):
            self._p.disconnect(self.client)
        self.client = None


def projection_matrix(K: np.ndarray, size: tuple[int, int]) -> list[float]:
    """OpenGL projection (column-major) that puts world points at the pixels ``K`` predicts.

    TinyRenderer samples column j at x = j but row i at y = i + 1 (it flips rows), hence the ``+ 1`` on cy:
    with it a point projecting to (u, v) under ``K`` lands in pixel (round(u), round(v)).
    """
    h, w = size
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    P = np.array([[2 * fx / w, 0, 1 - 2 * cx / w, 0], [0, 2 * fy / h, 2 * (cy + 1) / h - 1, 0],
                  [0, 0, -(FAR + NEAR) / (FAR - NEAR), -2 * FAR * NEAR / (FAR - NEAR)], [0, 0, -1, 0]])
    return P.T.reshape(-1).tolist()
