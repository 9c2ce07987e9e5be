"""Racecar-Gym scene folders: ``<track>.yml``, ``<track>.sdf`` (models ``walls`` and ``floor``), ``maps/maps.npz``.

A user with Racecar-Gym's track files points ``track`` at such a folder. The centre line comes from the maps: for
each band of the progress grid (``norm_distance_from_start``) the drivable pixel farthest from the walls is the
middle of the corridor there; those points in progress order, smoothed, are the centre line, and their distance to
the nearest wall is the lane half-width. Every problem with the folder is reported as one
:class:`SceneFolderError` that names the file.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from avlib.envs.racecar.config import RacecarEnvConfig
from avlib.envs.racecar.scene import Scene, build_generated
from avlib.envs.racecar.texture import draw_map_ground
from avlib.envs.racecar.track import SHAPES, Centerline, generate_track

MAP_KEYS = ("norm_distance_from_start", "norm_distance_to_obstacle", "drivable_area")


class SceneFolderError(ValueError):
    """A Racecar-Gym scene folder is missing a file or has one that cannot be used; the message names it."""


def load_track(client: Any, cfg: RacecarEnvConfig) -> Scene:
    """The scene named by ``cfg.track``: a generated shape, or a Racecar-Gym scene folder path."""
    if cfg.track in SHAPES:
        line = generate_track(cfg.track, cfg.track_seed, half_width=cfg.half_width_m,
                              clearance=2 * (cfg.half_width_m + cfg.wall_offset_m) + 0.6)
        return build_generated(client, line, cfg.track, cfg.track_seed, wall_offset=cfg.wall_offset_m,
                               floor_texture=cfg.ground == "pybullet")
    if os.path.isdir(cfg.track):
        return load_scene_folder(client, cfg.track)
    raise ValueError(f"track {cfg.track!r} is neither a generated shape ({', '.join(SHAPES)}) nor an existing "
                     "Racecar-Gym scene folder; give one of the shapes or the folder's path")


def read_spec(folder: Path) -> dict:
    """``<track>.yml``: at least ``resolution`` (m/px, > 0) and ``origin`` ([x, y, ...] of the map's corner)."""
    import yaml

    path = folder / f"{folder.name}.yml"
    if not path.is_file():
        raise SceneFolderError(f"{path}: missing; a Racecar-Gym scene folder holds <track>.yml named after the folder")
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise SceneFolderError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(spec, dict):
        raise SceneFolderError(f"{path}: expected a mapping with 'resolution' and 'origin', got {type(spec).__name__}")
    res, origin = spec.get("resolution"), spec.get("origin")
    if not isinstance(res, int | float) or isinstance(res, bool) or not res > 0:
        raise SceneFolderError(f"{path}: 'resolution' must be a positive number of metres per pixel, got {res!r}")
    if (not isinstance(origin, list) or len(origin) < 2
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in origin)):
        raise SceneFolderError(f"{path}: 'origin' must be a list [x, y, z] of numbers, got {origin!r}")
    return {"resolution": float(res), "origin": (float(origin[0]), float(origin[1]))}


def read_meshes(folder: Path) -> dict[str, Path]:
    """Mesh files of the ``walls`` and ``floor`` models in ``<track>.sdf``, checked to exist and hold faces."""
    path = folder / f"{folder.name}.sdf"
    if not path.is_file():
        raise SceneFolderError(f"{path}: missing; a Racecar-Gym scene folder holds <track>.sdf with models walls, floor")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise SceneFolderError(f"{path}: not valid SDF/XML ({exc})") from None
    meshes = {}
    for name in ("walls", "floor"):
        model = next((m for m in root.iter("model") if m.get("name") == name), None)
        uri = None if model is None else model.find(".//collision//mesh/uri")
        if uri is None or not (uri.text or "").strip():
            raise SceneFolderError(f"{path}: no model named {name!r} with a collision mesh <uri>")
        mesh = folder / uri.text.strip().removeprefix("file://").removeprefix("model://")
        _check_obj(mesh)
        meshes[name] = mesh
    return meshes


def _check_obj(mesh: Path) -> None:
    """Fail early (PyBullet would only print a warning) unless ``mesh`` is an OBJ file with vertices and faces."""
    if not mesh.is_file():
        raise SceneFolderError(f"{mesh}: mesh file missing (named in the scene's .sdf)")
    text = mesh.read_text(errors="replace")
    if "\nv " not in "\n" + text or "\nf " not in "\n" + text:
        raise SceneFolderError(f"{mesh}: not a Wavefront OBJ mesh with vertices and faces")


def read_maps(folder: Path) -> dict[str, np.ndarray]:
    """``maps/maps.npz``: the three grids Racecar-Gym uses, all 2-D and of one shape."""
    path = folder / "maps" / "maps.npz"
    if not path.is_file():
        raise SceneFolderError(f"{path}: missing; a Racecar-Gym scene folder holds maps/maps.npz")
    try:
        with np.load(path, allow_pickle=False) as npz:
            found = list(npz.files)
            missing = [k for k in MAP_KEYS if k not in found]
            if missing:
                raise SceneFolderError(f"{path}: missing grid(s) {', '.join(missing)}; found {', '.join(found) or 'none'}; "
                                       f"expected {', '.join(MAP_KEYS)}")
            maps = {k: np.asarray(npz[k]) for k in MAP_KEYS}
    except SceneFolderError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise SceneFolderError(f"{path}: not a readable .npz archive ({exc})") from None
    shapes = {k: v.shape for k, v in maps.items()}
    if len(set(shapes.values())) != 1 or maps["drivable_area"].ndim != 2:
        raise SceneFolderError(f"{path}: grids must be 2-D and of one shape, got {shapes}")
    if not np.any(maps["drivable_area"] > 0):
        raise SceneFolderError(f"{path}: 'drivable_area' has no drivable pixel")
    return maps


def centerline_from_maps(maps: dict[str, np.ndarray], resolution: float, origin: tuple[float, float],
                         bins: int = 600) -> Centerline:
    """The centre line of a scene: per progress band, the drivable pixel farthest from the walls (see module doc)."""
    import cv2
    from scipy.ndimage import gaussian_filter1d

    drivable = (maps["drivable_area"] > 0).astype(np.uint8)
    clearance = cv2.distanceTransform(drivable, cv2.DIST_L2, 5) * resolution
    rows, cols = np.nonzero(drivable)
    band = np.clip((maps["norm_distance_from_start"][rows, cols] * bins).astype(np.int64), 0, bins - 1)
    # Sort by (band, clearance): the last pixel of each band is its ridge point.
    order = np.lexsort((clearance[rows, cols], band))
    last = order[np.r_[np.flatnonzero(np.diff(band[order])), len(order) - 1]]
    if len(last) < 16:
        raise SceneFolderError(f"maps: 'norm_distance_from_start' spans only {len(last)} of {bins} progress bands; "
                               "it must rise from 0 at the start to 1 around the track")
    h = drivable.shape[0]
    xy = np.column_stack([origin[0] + (cols[last] + 0.5) * resolution, origin[1] + (h - rows[last] - 0.5) * resolution])
    width = gaussian_filter1d(clearance[rows[last], cols[last]], 2.0, mode="wrap")
    return Centerline.from_points(gaussian_filter1d(xy, 2.0, axis=0, mode="wrap"), width)


def load_scene_folder(client: Any, folder: str | os.PathLike) -> Scene:
    """Load a Racecar-Gym scene folder into ``client``: walls and floor meshes, maps, centre line, ground texture."""
    import pybullet as p

    from avlib.envs.racecar.scene import WALL_RGBA

    folder = Path(folder).resolve()
    spec = read_spec(folder)
    meshes = read_meshes(folder)
    maps = read_maps(folder)
    try:
        line = centerline_from_maps(maps, spec["resolution"], spec["origin"])
    except SceneFolderError as exc:
        raise SceneFolderError(f"{folder / 'maps' / 'maps.npz'}: {exc}") from None
    bodies = {}
    for name, mesh in meshes.items():
        col = client.createCollisionShape(p.GEOM_MESH, fileName=str(mesh), flags=p.GEOM_FORCE_CONCAVE_TRIMESH)
        vis = client.createVisualShape(p.GEOM_MESH, fileName=str(mesh),
                                       rgbaColor=list(WALL_RGBA) if name == "walls" else [0.45, 0.45, 0.47, 1.0])
        if col < 0 or vis < 0:
            raise SceneFolderError(f"{mesh}: PyBullet could not build a shape from this mesh")
        bodies[name] = client.createMultiBody(0, col, vis)
    ground = draw_map_ground(maps["drivable_area"] > 0, line, spec["resolution"], spec["origin"])
    # The floor mesh keeps its plain colour (it has no texture coordinates); the cameras warp `ground` onto it.
    return Scene(floor=bodies["floor"], walls=bodies["walls"], line=line, name=folder.name, ground=ground)
