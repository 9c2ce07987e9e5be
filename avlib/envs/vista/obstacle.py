"""The obstacle car: a box-built car body drawn into synthesized views, its footprint and collisions.

The body is three convex parts, drawn back to front: four octagonal wheels (sorted by depth), the lower
body, then the cabin on top. For a camera above the hood (VISTA's rig is 1.77 m high, the hood 1.0 m) that
order is the exact visibility order, and back-face culling removes the hidden faces of each convex part, so
no depth buffer is needed. Faces crossing the camera's near plane are clipped in camera space. Shading is
Lambertian under one directional light; as VISTA does for its meshes, the paint is moved toward the mean
colour of the background by ``recoloring_factor`` so the car matches the recording's exposure.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from avlib.envs.vista.regions import Region
from avlib.envs.vista.reward import footprint_local
from avlib.envs.vista.synthesis import CameraModel

PAINTS = np.array([[20, 20, 22], [30, 60, 160], [30, 120, 50], [170, 25, 25], [225, 225, 225], [220, 190, 30],
                   [120, 120, 125]], dtype=np.float64)
"""Body colours, RGB: VISTA's mesh textures Black, Blue, Green, Red, White, Yellow, Grey."""
GLASS = np.array([45.0, 55.0, 65.0])
TYRE = np.array([25.0, 25.0, 25.0])
LIGHT = np.array([0.3, -0.4, 0.866]) / np.linalg.norm([0.3, -0.4, 0.866])
"""Direction toward the light, world axes (mostly overhead)."""
AMBIENT, DIFFUSE = 0.35, 0.65
NEAR = 0.05
"""Near clipping plane, metres in front of the camera."""
SHIFT = 4
"""Sub-pixel bits for cv2.fillConvexPoly."""


def _box(x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> tuple[np.ndarray, list, list]:
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)])
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    normals = [[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]]
    return v, faces, normals


def _wheel(x: float, y0: float, y1: float, r: float, sides: int = 8) -> tuple[np.ndarray, list, list]:
    a = (np.arange(sides) + 0.5) * 2 * math.pi / sides
    ring = np.stack([x + r * np.cos(a), r + r * np.sin(a)], 1)
    v = np.concatenate([np.insert(ring, 1, y, axis=1) for y in (y0, y1)])
    faces = [[i, (i + 1) % sides, sides + (i + 1) % sides, sides + i] for i in range(sides)]
    mid = a + math.pi / sides
    normals = [[math.cos(m), 0.0, math.sin(m)] for m in mid]
    faces += [list(range(sides)), list(range(2 * sides - 1, sides - 1, -1))]
    normals += [[0, -1, 0], [0, 1, 0]]
    return v, faces, normals


@dataclass
class _Part:
    vertices: np.ndarray
    faces: list[np.ndarray]
    normals: np.ndarray
    colour: np.ndarray


def car_parts(length: float = 5.0, width: float = 2.0, wheel_base: float = 2.78) -> list[_Part]:
    """The car in its own frame (x forward, y left, z up, origin at the footprint centre).

    Returns the parts in drawing order: wheels (front-left, front-right, rear-left, rear-right), body, cabin.
    """
    hl, hw, r = length / 2, width / 2, 0.35
    parts = []
    for x in (wheel_base / 2, -wheel_base / 2):
        for y0, y1 in ((hw - 0.3, hw - 0.05), (-hw + 0.05, -hw + 0.3)):
            v, f, n = _wheel(x, y0, y1, r)
            parts.append(_Part(v, [np.array(i) for i in f], np.array(n, float), TYRE))
    for box, colour in (((-hl, hl, -hw, hw, 0.3, 1.0), None), ((-1.4, 1.0, -hw + 0.15, hw - 0.15, 1.0, 1.5), GLASS)):
        v, f, n = _box(*box)
        parts.append(_Part(v, [np.array(i) for i in f], np.array(n, float), colour))
    return parts


@functools.lru_cache(maxsize=8)
def _car_model(length: float, width: float, wheel_base: float) -> tuple:
    """All parts merged: vertices, faces, faces padded to one length (first vertex repeated, for vectorized
    bounds), normals, fixed colours, which faces take the paint, each face's part index, a point on each
    face and the wheel centres."""
    parts = car_parts(length, width, wheel_base)
    sizes = np.cumsum([0] + [len(p.vertices) for p in parts])
    faces = [f + base for p, base in zip(parts, sizes, strict=False) for f in p.faces]
    longest = max(len(f) for f in faces)
    padded = np.array([np.pad(f, (0, longest - len(f)), mode="edge") for f in faces])
    fixed = np.array([np.zeros(3) if p.colour is None else p.colour for p in parts for _ in p.faces], np.float64)
    painted = np.array([p.colour is None for p in parts for _ in p.faces])
    group = np.array([g for g, p in enumerate(parts) for _ in p.faces])
    vertices = np.concatenate([p.vertices for p in parts])
    centres = vertices[padded].mean(1)  # a point on each face (padding keeps it a convex combination)
    wheels = np.array([centres[group == g].mean(0) for g in range(4)])
    return (vertices, faces, padded, np.concatenate([p.normals for p in parts]), fixed, painted, group, centres, wheels)


def footprint(pose: tuple[float, float, float], length: float, width: float) -> np.ndarray:
    """Corners (4, 2) of a car's ground rectangle at ``pose`` (counter-clockwise)."""
    x, y, h = pose
    c, s = math.cos(h), math.sin(h)
    return footprint_local(length, width) @ np.array([[c, s], [-s, c]]) + (x, y)


class ObstacleCar:
    """A car at a world pose (static, or moved by :meth:`move_to`), with its faces, normals and shading.

    Args:
        pose: ``(x, y, heading)`` of the footprint centre.
        paint: RGB body colour (0..255).
        length, width, wheel_base: body dimensions in metres.
        recoloring_factor: weight of the background mean in the paint (VISTA: 0.5).
    """

    def __init__(self, pose: tuple[float, float, float], paint: np.ndarray, length: float = 5.0, width: float = 2.0,
                 wheel_base: float = 2.78, recoloring_factor: float = 0.5) -> None:
        self.length, self.width = length, width
        self.recoloring_factor = recoloring_factor
        (self._verts, self.faces, self._padded, self._normals, fixed, painted, self._group, self._centres,
         self._wheels) = _car_model(length, width, wheel_base)
        self.colours = np.where(painted[:, None], np.asarray(paint, np.float64), fixed)
        self._homogeneous = np.ones((len(self._verts), 4))
        self._local_footprint = footprint_local(length, width)
        self.move_to(pose)

    def move_to(self, pose: tuple[float, float, float]) -> None:
        """Place the car at ``pose`` (a moving car is moved every step; its shading follows its heading)."""
        self.pose = pose
        x, y, h = pose
        c, s = math.cos(h), math.sin(h)
        rot_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # the rotation, transposed
        offset = np.array([x, y, 0.0])
        self.vertices = self._verts @ rot_t + offset
        self.normals = self._normals @ rot_t
        self.centres = self._centres @ rot_t + offset
        self.shade = AMBIENT + DIFFUSE * np.maximum(self.normals @ LIGHT, 0.0)
        self._wheel_centres = self._wheels @ rot_t + offset
        self._homogeneous[:, :3] = self.vertices
        self._normal_dot_centre = np.einsum("ij,ij->i", self.normals, self.centres)
        self.footprint = self._local_footprint @ rot_t[:2, :2] + (x, y)

    def _order(self, cam_pos: np.ndarray) -> np.ndarray:
        """Painter's order: wheels far to near, then the body, then the cabin."""
        wheel_depth = ((self._wheel_centres - cam_pos) ** 2).sum(1)
        key = np.where(self._group < 4, -wheel_depth[np.minimum(self._group, 3)], self._group.astype(float) * 1e9)
        return np.argsort(key, kind="stable")

    def draw(self, image: np.ndarray, model: CameraModel, ego: tuple[float, float, float], region: Region,
             yaw_offset: float = 0.0) -> bool:
        """Paint the car into ``image`` (the rendered ``region`` of the ego view at pose ``ego``) in place.

        ``yaw_offset``: the ego's yaw relative to the recorded pose, which the ``vista`` convention's object
        camera depends on (:meth:`CameraModel.world_projection`).

        Returns:
            Whether any face was drawn.
        """
        import cv2

        cam_pos = np.array([ego[0], ego[1], model.height_m])
        # A face is seen from its front side: n . (centre - camera) < 0.
        visible = self._normal_dot_centre < self.normals @ cam_pos
        uvw = self._homogeneous @ model.world_projection(ego, region, yaw_offset).T
        z = uvw[:, 2]
        if z.max() <= NEAR:
            return False
        all_front = z.min() > NEAR
        if all_front:
            uv = uvw[:, :2] / z[:, None]
            face_uv = uv[self._padded]
            inside = ((face_uv.max(1) >= -1.0) & (face_uv.min(1) <= (region.width, region.height))).all(1)
            visible &= inside
        else:
            cam = model.world_to_camera(ego, self.vertices, yaw_offset)
            visible &= (z[self._padded] > NEAR).any(1)
        if not visible.any():
            return False
        f = self.recoloring_factor
        mean = np.array(cv2.mean(image)[:3])
        rgb = np.clip(((1.0 - f) * self.colours + f * mean) * self.shade[:, None], 0, 255).tolist()
        pts = np.round(uv * (1 << SHIFT)).astype(np.int32) if all_front else None
        order = self._order(cam_pos)
        for i in order[visible[order]].tolist():
            if all_front:
                poly = pts[self.faces[i]]
            else:
                clipped = _clipped(model, region, cam[self.faces[i]])
                if clipped is None:
                    continue
                poly = np.round(clipped * (1 << SHIFT)).astype(np.int32)
            cv2.fillConvexPoly(image, poly, rgb[i], cv2.LINE_8, SHIFT)
        return True


def _clipped(model: CameraModel, region: Region, poly: np.ndarray) -> np.ndarray | None:
    """A camera-space face clipped to z >= NEAR (Sutherland-Hodgman, one plane), in region pixels."""
    out = []
    n = len(poly)
    for k in range(n):
        a, b = poly[k], poly[(k + 1) % n]
        if a[2] >= NEAR:
            out.append(a)
        if (a[2] >= NEAR) != (b[2] >= NEAR):
            w = (NEAR - a[2]) / (b[2] - a[2])
            out.append(a + w * (b - a))
    if len(out) < 3:
        return None
    return region.from_full(model.project(np.array(out)))
