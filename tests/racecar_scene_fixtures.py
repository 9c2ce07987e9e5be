"""A Racecar-Gym scene folder built from the format's definition, independently of ``avlib.envs.racecar.export``.

The folder follows ``reference/racecar_gym.md`` §1 and Racecar-Gym's ``models/scenes/<track>/`` files: a
``<track>.yml`` with a nested ``map:`` block, an ``.sdf`` with static models ``walls`` and ``floor`` whose
collision meshes are OBJ files, ``maps/maps.npz`` in Racecar-Gym's GridMap pixel convention
(``px = int(H - (y - oy) / res)``, ``py = int((x - ox) / res)``) and ``maps/starts.npz`` (``data``, 4 x 6: x, y, z,
roll, pitch, yaw per car). The track is a ring: centre ``(0, RADIUS)``, driven counter-clockwise from ``(0, 0)``
heading +x, corridor +-``HALF_WIDTH`` between the walls.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

RADIUS = 6.0
HALF_WIDTH = 1.2
RESOLUTION = 0.05
ORIGIN = (-8.05, -1.95)
START_ANGLE = np.deg2rad(30.0)
"""Car 0 of the starting grid stands this far round the ring from the progress map's start, 0.4 m inside."""

YML = """name: {name}
sdf: {name}.sdf
map:
  resolution: {resolution}
  origin: [{ox}, {oy}, 0.0]
  maps: maps/maps.npz
  starting_grid: maps/starts.npz
  checkpoints: 5

physics:
  gravity: -9.81

simulation:
  time_step: 0.01
  rendering: True
"""

SDF = """<?xml version="1.0" encoding="UTF-8"?>
<sdf version="1.6">
  <world name="{name}">
    <gravity>0 0 -9.8</gravity>
{models}  </world>
</sdf>
"""

SDF_MODEL = """    <model name="{model}">
      <static>1</static>
      <pose frame="">0 0 0 0 0 0</pose>
      <link name="link_d0">
        <inertial><mass>0</mass></inertial>
        <collision concave="yes" name="collision_0">
          <geometry><mesh><scale>1 1 1</scale><uri>{uri}</uri></mesh></geometry>
        </collision>
        <visual name="visual">
          <geometry><mesh><scale>1 1 1</scale><uri>{uri}</uri></mesh></geometry>
        </visual>
      </link>
    </model>
"""


def ring_point(angle: float, radius: float) -> np.ndarray:
    """The point ``angle`` rad counter-clockwise round the ring from its start, ``radius`` m from the ring's centre."""
    theta = angle - np.pi / 2
    return np.array([radius * np.cos(theta), RADIUS + radius * np.sin(theta)])


def cell_centres(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """World x, y of every grid cell's centre, inverting Racecar-Gym's ``GridMap.to_pixel``."""
    h, w = shape
    rows, cols = np.mgrid[0:h, 0:w]
    return ORIGIN[0] + (cols + 0.5) * RESOLUTION, ORIGIN[1] + (h - rows - 0.5) * RESOLUTION


def ring_maps() -> dict[str, np.ndarray]:
    """``maps.npz``'s grids: progress (finish-line cells at 1.0, as Racecar-Gym's costmaps), wall distance, drivable."""
    shape = (int(np.ceil((2 * RADIUS + HALF_WIDTH + 0.75 - ORIGIN[1]) / RESOLUTION)),
             int(np.ceil(-2 * ORIGIN[0] / RESOLUTION)))
    x, y = cell_centres(shape)
    off = np.hypot(x, y - RADIUS) - RADIUS
    drivable = np.abs(off) < HALF_WIDTH
    progress = ((np.arctan2(y - RADIUS, x) + np.pi / 2) % (2 * np.pi)) / (2 * np.pi)
    progress[drivable & (x >= 0.0) & (x < RESOLUTION) & (y < RADIUS)] = 1.0
    return {"norm_distance_from_start": np.where(drivable, progress, 0.0),
            "norm_distance_to_obstacle": np.clip((HALF_WIDTH - np.abs(off)) / HALF_WIDTH, 0.0, 1.0),
            "drivable_area": drivable}


def starting_poses() -> np.ndarray:
    """``starts.npz``'s ``data``: car 0 at :data:`START_ANGLE`, 0.4 m inside; the others 0.6 m apart behind it."""
    rows = []
    for k in range(4):
        angle = START_ANGLE - 0.6 * k / RADIUS
        x, y = ring_point(angle, RADIUS - 0.4 * (-1) ** k)
        rows.append([x, y, 0.05, 0.0, 0.0, angle])  # the ring's tangent heading equals its angle from the start
    return np.array(rows)


def walls_obj(height: float = 1.0, segments: int = 128) -> str:
    """A Wavefront OBJ of the two walls: open vertical cylinders at +-:data:`HALF_WIDTH` round the ring's centre."""
    angles = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    verts, faces = [], []
    for wall, radius in enumerate((RADIUS - HALF_WIDTH, RADIUS + HALF_WIDTH)):
        verts += [f"v {radius * np.cos(a):.5f} {RADIUS + radius * np.sin(a):.5f} {z:.1f}" for z in (0.0, height)
                  for a in angles]
        base = 2 * segments * wall + 1  # OBJ indices count from 1 over all vertices
        for i in range(segments):
            j = (i + 1) % segments
            a, b, c, d = base + i, base + j, base + j + segments, base + i + segments
            faces += [f"f {a} {b} {c}", f"f {a} {c} {d}"]
    return "\n".join(verts + faces) + "\n"


def floor_obj(shape: tuple[int, int]) -> str:
    """A Wavefront OBJ quad under the whole grid."""
    h, w = shape
    x0, y0 = ORIGIN
    x1, y1 = x0 + w * RESOLUTION, y0 + h * RESOLUTION
    return f"v {x0} {y0} 0\nv {x1} {y0} 0\nv {x1} {y1} 0\nv {x0} {y1} 0\nf 1 2 3\nf 1 3 4\n"


def write_racecar_gym_folder(root: Path, name: str = "ring") -> Path:
    """Write the ring as ``root/name/`` in Racecar-Gym's layout; returns the folder."""
    folder = root / name
    (folder / "meshes").mkdir(parents=True)
    (folder / "maps").mkdir()
    maps = ring_maps()
    (folder / f"{name}.yml").write_text(YML.format(name=name, resolution=RESOLUTION, ox=ORIGIN[0], oy=ORIGIN[1]))
    models = SDF_MODEL.format(model="walls", uri="meshes/Walls.obj") + SDF_MODEL.format(model="floor", uri="meshes/Floor.obj")
    (folder / f"{name}.sdf").write_text(SDF.format(name=name, models=models))
    (folder / "meshes" / "Walls.obj").write_text(walls_obj())
    (folder / "meshes" / "Floor.obj").write_text(floor_obj(maps["drivable_area"].shape))
    np.savez_compressed(folder / "maps" / "maps.npz", **maps)
    np.savez_compressed(folder / "maps" / "starts.npz", data=starting_poses())
    return folder


def npz_with_header(path: Path, arrays: dict[str, np.ndarray], key: str, shape: tuple[int, ...], descr: str = "<f8") -> None:
    """Write ``arrays`` plus a member ``key`` whose ``.npy`` header claims ``shape`` (a few bytes of data follow).

    This is what a small file that asks for a huge allocation looks like: loading it would allocate ``shape``.
    """
    member = io.BytesIO()
    np.lib.format.write_array_header_1_0(member, {"descr": descr, "fortran_order": False, "shape": shape})
    member.write(b"\0" * 64)
    np.savez(path, **arrays)
    with zipfile.ZipFile(path, "a") as archive:
        archive.writestr(f"{key}.npy", member.getvalue())
