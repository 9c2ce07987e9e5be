"""Write a generated track as a Racecar-Gym scene folder, in Racecar-Gym's own layout.

``<name>.yml`` (``name``, ``sdf``, a ``map:`` block with ``resolution``, ``origin``, ``maps``, ``starting_grid``,
``checkpoints``, then ``physics`` and ``simulation``), ``<name>.sdf`` (models ``walls`` and ``floor``),
``meshes/Walls.obj``, ``meshes/Floor.obj``, ``maps/maps.npz`` and ``maps/starts.npz`` (see
``reference/racecar_gym.md`` §1), so a generated track can be driven there, and it exercises
:mod:`avlib.envs.racecar.scene_folder` in the tests. The maps are made here from the centre line: ``drivable_area``
is the corridor between the walls, ``norm_distance_from_start`` the arc length of the nearest centre-line point over
the track length, ``norm_distance_to_obstacle`` the distance transform over its max. The starting grid is a file of
cars on the centre line, car 0 at its start and the others 0.7 m apart behind it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from avlib.envs.racecar.scene import simplify, wall_mesh
from avlib.envs.racecar.track import TrackCenterline
from avlib.io import atomic_open, write_text

MAPS = "maps/maps.npz"
STARTS = "maps/starts.npz"

_SDF = """<?xml version="1.0"?>
<sdf version="1.6">
  <world name="{name}">
{models}  </world>
</sdf>
"""
_MODEL = """    <model name="{model}">
      <static>true</static>
      <link name="{model}_link">
        <collision name="{model}_collision"><geometry><mesh><uri>{uri}</uri></mesh></geometry></collision>
        <visual name="{model}_visual"><geometry><mesh><uri>{uri}</uri></mesh></geometry></visual>
      </link>
    </model>
"""


def obj_text(vertices: np.ndarray, triangles: np.ndarray) -> str:
    """A Wavefront OBJ of triangles (indices 0-based in, 1-based out)."""
    lines = [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles.reshape(-1, 3)]
    return "\n".join(lines) + "\n"


def track_maps(line: TrackCenterline, wall_distance: float, resolution: float,
               margin: float = 1.0) -> tuple[dict[str, np.ndarray], tuple[float, float]]:
    """The three Racecar-Gym grids of a track whose walls stand ``wall_distance`` from the centre line."""
    import cv2
    from scipy.spatial import cKDTree

    lo = line.xy.min(axis=0) - wall_distance - margin
    hi = line.xy.max(axis=0) + wall_distance + margin
    w, h = (np.ceil((hi - lo) / resolution)).astype(int)

    def to_px(xy: np.ndarray) -> np.ndarray:
        return np.round(np.column_stack([(xy[:, 0] - lo[0]) / resolution - 0.5,
                                         h - (xy[:, 1] - lo[1]) / resolution - 0.5]) * 16).astype(np.int32)

    left = cv2.fillPoly(np.zeros((h, w), np.uint8), [to_px(line.offset(wall_distance))], 1, shift=4)
    right = cv2.fillPoly(np.zeros((h, w), np.uint8), [to_px(line.offset(-wall_distance))], 1, shift=4)
    drivable = left ^ right
    rows, cols = np.nonzero(drivable)
    centres = np.column_stack([lo[0] + (cols + 0.5) * resolution, lo[1] + (h - rows - 0.5) * resolution])
    _, nearest = cKDTree(line.xy).query(centres)
    progress = np.zeros((h, w), np.float64)
    progress[rows, cols] = line.s[nearest] / line.length
    dist = cv2.distanceTransform(drivable, cv2.DIST_L2, 5).astype(np.float64)
    maps = {"norm_distance_from_start": progress, "norm_distance_to_obstacle": dist / dist.max(),
            "drivable_area": drivable.astype(np.float64)}
    return maps, (float(lo[0]), float(lo[1]))


def write_scene_folder(folder: str | Path, line: TrackCenterline, wall_distance: float, resolution: float = 0.05,
                       wall_height: float = 1.0) -> Path:
    """Write ``line`` with walls at +-``wall_distance`` as the scene folder ``folder`` (its name is the track name).

    Returns the folder. Every file is written atomically.
    """
    folder = Path(folder)
    name = folder.name
    maps, origin = track_maps(line, wall_distance, resolution)
    sides = [simplify(line.offset(wall_distance)), simplify(line.offset(-wall_distance))]
    wv, wi = wall_mesh(sides, wall_height, inward=[True, False])
    write_text(folder / "meshes" / "Walls.obj", obj_text(wv, wi))
    h, w = maps["drivable_area"].shape
    x1, y1 = origin[0] + w * resolution, origin[1] + h * resolution
    floor_v = np.array([[origin[0], origin[1], 0.0], [x1, origin[1], 0.0], [x1, y1, 0.0], [origin[0], y1, 0.0]])
    write_text(folder / "meshes" / "Floor.obj", obj_text(floor_v, np.array([0, 1, 2, 0, 2, 3])))
    models = "".join(_MODEL.format(model=m, uri=f"meshes/{f}") for m, f in (("walls", "Walls.obj"), ("floor", "Floor.obj")))
    write_text(folder / f"{name}.sdf", _SDF.format(name=name, models=models))
    write_text(folder / f"{name}.yml", scene_yml(name, resolution, origin))
    _write_npz(folder / MAPS, maps)
    _write_npz(folder / STARTS, {"data": starting_grid(line)})
    return folder


def scene_yml(name: str, resolution: float, origin: tuple[float, float]) -> str:
    """The ``<name>.yml`` of a scene folder, as Racecar-Gym lays it out."""
    import yaml

    spec = {
        "name": name,
        "sdf": f"{name}.sdf",
        "map": {"resolution": resolution, "origin": [round(origin[0], 6), round(origin[1], 6), 0.0], "maps": MAPS,
                "starting_grid": STARTS, "checkpoints": 5},
        "physics": {"gravity": -9.81},
        "simulation": {"time_step": 0.01, "rendering": False},
    }
    return yaml.safe_dump(spec, sort_keys=False, default_flow_style=None)


def starting_grid(line: TrackCenterline, cars: int = 4, gap_m: float = 0.7) -> np.ndarray:
    """``starts.npz``'s ``data``: one pose (x, y, z, roll, pitch, yaw) per car, in single file behind the start."""
    poses = []
    for k in range(cars):
        xy, yaw = line.pose_at(-gap_m * k)
        poses.append([xy[0], xy[1], 0.05, 0.0, 0.0, yaw])
    return np.array(poses)


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` as a compressed ``.npz`` at ``path``, atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    with atomic_open(path, "wb") as fh:
        fh.write(buf.getvalue())
