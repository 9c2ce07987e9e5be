"""PyBullet bodies of a track: a textured floor and the walls, for generated tracks.

A scene is what the car drives in: the floor (collision plane + textured visual mesh), one static concave mesh of
walls (Racecar-Gym's `walls` body, whose contacts are crashes) and the centre line progress is measured on.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from typing import Any

import numpy as np

from avlib.envs.racecar.texture import GroundTexture, draw_ground
from avlib.envs.racecar.track import TrackCenterline

WALL_RGBA = (0.82, 0.30, 0.26, 1.0)


@dataclass
class Scene:
    """The bodies of one track inside one physics client.

    Attributes:
        floor: body id of the floor (its contacts are normal driving).
        walls: body id of the walls (any contact with the car is a crash).
        line: the centre line progress, laps and the lane reward are measured on.
        name: the track's name (shape or scene-folder name).
        ground: the floor's texture (what the cameras warp onto the floor plane).
        grid_start: the env's ``grid`` start as (arc length, lateral offset, heading offset) on ``line``: a scene
            folder's ``starting_grid`` car 0, else the start of the line.
        checkpoints: Racecar-Gym's number of progress sections. Laps and wrong way are measured on the signed
            centre-line progress, which passes these sections in order by construction, so they need no count here.
    """

    floor: int
    walls: int
    line: TrackCenterline
    name: str
    ground: GroundTexture
    grid_start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    checkpoints: int = 5


def wall_mesh(polylines: list[np.ndarray], height: float, inward: list[bool]) -> tuple[np.ndarray, np.ndarray]:
    """Vertical strips of ``height`` metres over closed 2-D polylines, as (vertices (V, 3), triangle indices (T*3,)).

    The CPU renderer culls back faces, so each strip is wound to face the road: ``inward[k]`` is True when the
    road lies to the right of polyline ``k`` (the left wall, walked in driving direction). One winding also halves
    the triangles to render; collisions with a concave mesh happen from both sides anyway.
    """
    verts, tris = [], []
    base = 0
    for line, faces_right in zip(polylines, inward, strict=True):
        n = len(line)
        verts.append(np.vstack([np.column_stack([line, np.zeros(n)]), np.column_stack([line, np.full(n, height)])]))
        i = np.arange(n)
        j = (i + 1) % n
        quad = np.column_stack([i, j, j + n, i, j + n, i + n]) + base
        tris.append(quad if faces_right else quad[:, ::-1])
        base += 2 * n
    return np.vstack(verts), np.concatenate(tris).reshape(-1)


def simplify(polyline: np.ndarray, tolerance: float = 0.01) -> np.ndarray:
    """A closed polyline with as few vertices as keep it within ``tolerance`` metres (Douglas-Peucker)."""
    import cv2

    scale = 1000.0  # approxPolyDP works in the units it is given; millimetres keep the tolerance exact enough
    pts = (polyline * scale).astype(np.float32).reshape(-1, 1, 2)
    return cv2.approxPolyDP(pts, tolerance * scale, True).reshape(-1, 2).astype(np.float64) / scale


def _floor_grid(tex: GroundTexture, tile_m: float = 2.0) -> tuple[list, list, list]:
    """A tiled quad under the texture: vertices, indices, uvs.

    Tiles rather than one big quad, because the CPU renderer does not clip triangles at the near plane and a huge
    triangle passing under the camera renders wrongly.
    """
    nx = max(1, int(np.ceil(tex.width / tile_m)))
    ny = max(1, int(np.ceil(tex.height / tile_m)))
    u, v = np.meshgrid(np.linspace(0.0, 1.0, nx + 1), np.linspace(0.0, 1.0, ny + 1))
    xs, ys = tex.x0 + u * tex.width, tex.y0 + v * tex.height
    verts = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    uvs = np.column_stack([u.ravel(), v.ravel()])
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    tris = np.column_stack([a, b, c, a, c, d]).reshape(-1)
    return verts.tolist(), tris.tolist(), uvs.tolist()


def load_texture(client: Any, image_rgb: np.ndarray) -> int:
    """Load an RGB image as a PyBullet texture (pybullet reads textures only from files)."""
    import cv2

    fd, path = tempfile.mkstemp(suffix=".png", prefix="avlib_track_")
    os.close(fd)
    try:
        cv2.imwrite(path, cv2.cvtColor(image_rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_PNG_COMPRESSION, 1])
        return client.loadTexture(path)
    finally:
        os.remove(path)


def build_generated(client: Any, line: TrackCenterline, name: str, seed: int, wall_offset: float = 0.4,
                    wall_height: float = 0.5, texture_px: int = 2048, floor_texture: bool = True) -> Scene:
    """Create floor and walls of a generated track in ``client``.

    Args:
        client: a ``pybullet_utils.bullet_client.BulletClient``.
        line: the centre line; the road is +-``line.half_width``.
        name, seed: the track's name and seed (the seed also fixes the asphalt grain).
        wall_offset: verge between the road edge and the wall, metres.
        wall_height: wall height, metres.
        texture_px: longest side of the ground texture.
        floor_texture: also give the texture to PyBullet's floor (only needed when PyBullet draws the floor).
    """
    from avlib.envs.bullet import pybullet as p

    tex = draw_ground(line, extent_margin=wall_offset + 2.0, seed=seed, max_px=texture_px)
    verts, tris, uvs = _floor_grid(tex)
    vis = client.createVisualShape(p.GEOM_MESH, vertices=verts, indices=tris, uvs=uvs,
                                   normals=[[0.0, 0.0, 1.0]] * len(verts))
    col = client.createCollisionShape(p.GEOM_PLANE)
    floor = client.createMultiBody(0, col, vis)
    if floor_texture:
        client.changeVisualShape(floor, -1, textureUniqueId=load_texture(client, tex.image), rgbaColor=[1, 1, 1, 1])

    # Walls follow the road edges to within 1 cm, with few vertices on the straights: cheap to render.
    sides = [simplify(line.offset(line.half_width + wall_offset)), simplify(line.offset(-line.half_width - wall_offset))]
    wv, wi = wall_mesh(sides, wall_height, inward=[True, False])
    wall_col = client.createCollisionShape(p.GEOM_MESH, vertices=wv.tolist(), indices=wi.tolist(),
                                           flags=p.GEOM_FORCE_CONCAVE_TRIMESH)
    wall_vis = client.createVisualShape(p.GEOM_MESH, vertices=wv.tolist(), indices=wi.tolist(), rgbaColor=WALL_RGBA)
    walls = client.createMultiBody(0, wall_col, wall_vis)
    return Scene(floor=floor, walls=walls, line=line, name=name, ground=tex)
