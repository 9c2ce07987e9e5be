"""Triangle meshes of the road world, built with numpy: flat-shaded, textured, merged per material."""

from __future__ import annotations

import math

import numpy as np

from avlib.envs.vista.roads import RoadPolyline


class Mesh:
    """Vertices (n, 3), normals (n, 3), uvs (n, 2) and triangle indices (m*3,), appended in chunks."""

    def __init__(self) -> None:
        self._chunks: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self._count = 0

    def _cat(self, k: int, width: int) -> np.ndarray:
        return np.concatenate([c[k] for c in self._chunks]) if self._chunks else np.zeros((0, width))

    @property
    def vertices(self) -> np.ndarray:
        return self._cat(0, 3)

    @property
    def normals(self) -> np.ndarray:
        return self._cat(1, 3)

    @property
    def uvs(self) -> np.ndarray:
        return self._cat(2, 2)

    @property
    def indices(self) -> np.ndarray:
        return self._cat(3, 1).reshape(-1).astype(np.int64) if self._chunks else np.zeros(0, np.int64)

    @property
    def empty(self) -> bool:
        return not self._chunks

    def add_quad(self, corners: np.ndarray, uv: np.ndarray) -> None:
        """Append one planar quad (4 corners counter-clockwise seen from outside)."""
        self.add(corners, np.array([0, 1, 2, 0, 2, 3]), uv)

    def add(self, verts: np.ndarray, tris: np.ndarray, uv: np.ndarray, normals: np.ndarray | None = None) -> None:
        """Append vertices and triangles (indices local to ``verts``); flat normals from the first triangle."""
        verts = np.asarray(verts, np.float64)
        tris = np.asarray(tris, np.int64)
        if normals is None:
            a, b, c = verts[tris[0]], verts[tris[1]], verts[tris[2]]
            n = np.cross(b - a, c - a)
            normals = np.broadcast_to(n / max(np.linalg.norm(n), 1e-12), verts.shape)
        self._chunks.append((verts, np.asarray(normals, np.float64), np.asarray(uv, np.float64), tris + self._count))
        self._count += len(verts)


def road_strip(line: RoadPolyline, half_width: float, period: float, step: float = 2.0) -> Mesh:
    """The road as a flat ribbon along ``line``: u across (0 = right edge), v = arc length / ``period``."""
    s = np.arange(0.0, line.length, step)
    s = np.append(s, line.length)
    xy, heading = line.at(s)
    normal = np.stack([-np.sin(heading), np.cos(heading)], -1)
    right, left = xy - half_width * normal, xy + half_width * normal
    n = len(s)
    verts = np.zeros((2 * n, 3))
    verts[0::2, :2], verts[1::2, :2] = right, left
    uv = np.zeros((2 * n, 2))
    uv[0::2, 0], uv[1::2, 0] = 0.0, 1.0
    uv[0::2, 1] = uv[1::2, 1] = s / period
    k = np.arange(n - 1) * 2
    tris = np.stack([k, k + 3, k + 1, k, k + 2, k + 3], -1).reshape(-1)
    m = Mesh()
    m.add(verts, tris, uv, np.tile([0.0, 0.0, 1.0], (2 * n, 1)))
    return m


def _prism(m: Mesh, cx: float, cy: float, radius: float, z0: float, z1: float, sides: int, yaw: float = 0.0,
           radius_top: float | None = None, tile: float = 3.0) -> None:
    """Vertical prism (or frustum with ``radius_top``) with a top cap; each face flat shaded."""
    rt = radius if radius_top is None else radius_top
    ang = yaw + np.arange(sides + 1) * 2 * math.pi / sides
    for i in range(sides):
        a0, a1 = ang[i], ang[i + 1]
        quad = np.array([[cx + radius * math.cos(a0), cy + radius * math.sin(a0), z0],
                         [cx + radius * math.cos(a1), cy + radius * math.sin(a1), z0],
                         [cx + rt * math.cos(a1), cy + rt * math.sin(a1), z1],
                         [cx + rt * math.cos(a0), cy + rt * math.sin(a0), z1]])
        width = 2 * radius * math.sin(math.pi / sides)
        m.add_quad(quad, np.array([[0, 0], [width / tile, 0], [width / tile, (z1 - z0) / tile], [0, (z1 - z0) / tile]]))
    if rt > 0:
        top = np.array([[cx + rt * math.cos(a), cy + rt * math.sin(a), z1] for a in ang[:-1]])
        tris = np.array([[0, i, i + 1] for i in range(1, sides - 1)]).reshape(-1)
        m.add(top, tris, (top[:, :2] - [cx, cy]) / tile)


def _crown(m: Mesh, cx: float, cy: float, radius: float, z0: float, z1: float, sides: int = 7) -> None:
    """A tree crown: a bulging bicone (two frusta and a point), cheap and readable at a distance."""
    zm = z0 + 0.4 * (z1 - z0)
    _prism(m, cx, cy, radius * 0.55, z0, zm, sides, radius_top=radius)
    _prism(m, cx, cy, radius, zm, z1, sides, radius_top=0.0)


def _box(m_wall: Mesh, m_roof: Mesh, o: dict) -> None:
    w, d, h = o["size"]
    c, s = math.cos(o["yaw"]), math.sin(o["yaw"])
    local = np.array([[-w / 2, -d / 2], [w / 2, -d / 2], [w / 2, d / 2], [-w / 2, d / 2]])
    xy = local @ np.array([[c, s], [-s, c]]) + [o["x"], o["y"]]
    for i in range(4):
        a, b = xy[i], xy[(i + 1) % 4]
        length = float(np.hypot(*(b - a)))
        quad = np.array([[*a, 0.0], [*b, 0.0], [*b, h], [*a, h]])
        m_wall.add_quad(quad, np.array([[0, 0], [length / 3, 0], [length / 3, h / 3], [0, h / 3]]))
    roof = np.column_stack([xy, np.full(4, h)])
    m_roof.add_quad(roof, local / 3)


def roadside(objects: list[dict]) -> dict[str, Mesh]:
    """All roadside objects merged into one mesh per material (texture)."""
    groups: dict[str, Mesh] = {}

    def g(name: str) -> Mesh:
        return groups.setdefault(name, Mesh())

    for o in objects:
        w, d, h = o["size"]
        x, y, v = o["x"], o["y"], o["variant"] % 4
        if o["kind"] == "post":
            _prism(g("post"), x, y, w / 2, 0.0, h * 0.8, 4, o["yaw"])
            _prism(g("post_band"), x, y, w / 2, h * 0.8, h, 4, o["yaw"])
        elif o["kind"] == "pole":
            _prism(g("pole"), x, y, w / 2, 0.0, h, 6)
            _prism(g("pole"), x, y, w, h, h + 0.3, 6)
        elif o["kind"] == "tree":
            _prism(g("trunk"), x, y, 0.18 + 0.02 * h, 0.0, h * 0.35, 5)
            _crown(g(f"crown{v}"), x, y, 0.5 * max(w, d), h * 0.25, h)
        elif o["kind"] == "building":
            _box(g(f"facade{v}"), g(f"roof{v}"), o)
    return groups
