"""Racecar-Gym scene folders: ``<track>.yml``, the ``.sdf`` it names (models ``walls`` and ``floor``), meshes, maps.

Racecar-Gym's own layout (``models/scenes/<track>/``; ``reference/racecar_gym.md`` §1)::
    name: austria
    sdf: austria.sdf
    map:
      resolution: 0.05                # metres per grid cell
      origin: [-50, -50, 0.0]         # world (x, y, z) of the grids' bottom-left corner
      maps: maps/maps.npz             # norm_distance_from_start, norm_distance_to_obstacle, drivable_area
      starting_grid: maps/starts.npz  # 'data': one start pose (x, y, z, roll, pitch, yaw) per car
      checkpoints: 5
    physics: {gravity: -9.81}
    simulation: {time_step: 0.01, rendering: true}

Its paths are relative to the folder (a mesh ``<uri>`` to the ``.sdf``'s folder) and must stay inside it. avlib's
earlier layout (``resolution``, ``origin``, ``checkpoints`` at the top level, fixed file names) is still read. Grids
follow Racecar-Gym's pixel convention: row ``H - (y - oy) / res``, column ``(x - ox) / res``.

The centre line: per band of the progress grid (``norm_distance_from_start``), the drivable pixel farthest from the
walls, in progress order and smoothed; its wall distance is the lane half-width. The env's ``grid`` start is car 0
of ``starting_grid`` when the folder has one, else the centre line where progress is 0.

Scene files are data from others: paths are confined to the folder and sizes bounded before anything is allocated
(``.npy`` headers give shapes and dtypes before the data is read). Every problem is one :class:`SceneFolderError`
line naming the file, the field and the value (quoted values cut at 80 characters).
"""

from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from avlib.envs.racecar.config import RacecarEnvConfig
from avlib.envs.racecar.scene import WALL_RGBA, Scene, build_generated
from avlib.envs.racecar.scene_files import SceneFolderError, check_size, clip, load_npz, npz_headers
from avlib.envs.racecar.texture import draw_map_ground
from avlib.envs.racecar.track import SHAPES, TrackCenterline, generate_track
from avlib.schema import BoundedLoader, quote

MAP_KEYS = ("norm_distance_from_start", "norm_distance_to_obstacle", "drivable_area")
RESOLUTION_RANGE = (0.005, 0.5)
"""Metres per grid cell a scene may use (Racecar-Gym's tracks: 0.05); finer cells blow up the ground's line kernels."""
MAX_ORIGIN_M = 1e5
MAX_MAP_CELLS = 4096 * 4096
"""Cells of one grid; Racecar-Gym's tracks have about 2000 x 2000."""
MAX_START_POSES = 64
MAX_CHECKPOINTS = 1000
MAX_TRACK_M = 5000.0
"""Longest centre line (its points are 5 cm apart)."""
MAX_TEXT_BYTES = 1 << 20
"""Largest ``.yml`` / ``.sdf`` / ``.mtl`` file."""
MAX_MESH_BYTES = 64 << 20


@dataclass(frozen=True)
class SceneSpec:
    """What ``<track>.yml`` says (see the module doc), its paths resolved inside the scene folder.

    ``starting_grid`` is None when the yml names none; ``origin`` is the grids' bottom-left corner (x, y).
    """

    resolution: float
    origin: tuple[float, float]
    sdf: Path
    maps: Path
    starting_grid: Path | None
    checkpoints: int


def load_track(client: Any, cfg: RacecarEnvConfig) -> Scene:
    """The scene named by ``cfg.track``: a generated shape, or a Racecar-Gym scene folder path."""
    if cfg.track in SHAPES:
        line = generate_track(cfg.track, cfg.track_seed, half_width=cfg.half_width_m,
                              clearance=2 * (cfg.half_width_m + cfg.wall_offset_m) + 0.6)
        return build_generated(client, line, cfg.track, cfg.track_seed, wall_offset=cfg.wall_offset_m,
                               floor_texture=cfg.ground == "pybullet")
    if os.path.isdir(cfg.track):
        return load_scene_folder(client, cfg.track)
    raise ValueError(f"track {quote(cfg.track)} is neither a generated shape ({', '.join(SHAPES)}) nor an existing "
                     "Racecar-Gym scene folder; give one of the shapes or the folder's path")


def inside(folder: Path, base: Path, value: Any, source: Path, field: str) -> Path:
    """The file ``value`` (from ``field`` of ``source``) names, relative to ``base``; it must lie inside ``folder``.

    ``file://`` and ``model://`` prefixes are dropped; absolute paths, ``..`` and links leading out are refused.
    """
    if not isinstance(value, str) or not value.strip():
        raise SceneFolderError(f"{source}: {field} must be a file path relative to the scene folder, got {quote(value)}")
    text = value.strip().removeprefix("file://").removeprefix("model://")
    path = (base / text).resolve()
    if Path(text).is_absolute() or not path.is_relative_to(folder):
        linked = Path(os.path.normpath(base / text)).is_relative_to(folder)
        where = "a link to outside" if linked else "outside"
        raise SceneFolderError(f"{source}: {field} is {quote(value)}, {where} the scene folder {folder.name}/; "
                               "give a relative path to a file inside it")
    return path


def _number(value: Any, source: Path, field: str, lo: float, hi: float, what: str, kind: type = float) -> Any:
    """``value`` as a ``kind`` (float, or int for whole numbers only) in [lo, hi], or an error: it must be ``what``."""
    if not isinstance(value, int | kind) or isinstance(value, bool) or not lo <= value <= hi:
        raise SceneFolderError(f"{source}: '{field}' must be {what}, got {quote(value)}")
    return kind(value)


def read_spec(folder: Path) -> SceneSpec:
    """``<track>.yml`` in Racecar-Gym's layout (a ``map:`` block) or avlib's earlier one (top-level fields)."""
    path = folder / f"{folder.name}.yml"
    if not path.is_file():
        raise SceneFolderError(f"{path}: missing; a Racecar-Gym scene folder holds <track>.yml named after the folder")
    spec = _read_yaml(path)
    if "map" in spec:
        fields, prefix = spec["map"], "map."
        if not isinstance(fields, dict):
            raise SceneFolderError(f"{path}: 'map' must be a mapping (resolution, origin, maps, starting_grid, "
                                   f"checkpoints), got {quote(fields)}")
    elif "resolution" in spec:
        fields, prefix = spec, ""
    else:
        raise SceneFolderError(f"{path}: no 'map:' block; Racecar-Gym's <track>.yml has map: {{resolution, origin, "
                               "maps, starting_grid, checkpoints}")
    lo, hi = RESOLUTION_RANGE
    grid = fields.get("starting_grid")
    return SceneSpec(
        resolution=_number(fields.get("resolution"), path, f"{prefix}resolution", lo, hi,
                           f"a positive number of metres per pixel, {lo} to {hi} (Racecar-Gym's tracks: 0.05)"),
        origin=_read_origin(fields.get("origin"), path, f"{prefix}origin"),
        sdf=inside(folder, folder, spec.get("sdf", f"{folder.name}.sdf"), path, "'sdf'"),
        maps=inside(folder, folder, fields.get("maps", "maps/maps.npz"), path, f"'{prefix}maps'"),
        starting_grid=None if grid is None else inside(folder, folder, grid, path, f"'{prefix}starting_grid'"),
        checkpoints=_number(fields.get("checkpoints", 5), path, f"{prefix}checkpoints", 1, MAX_CHECKPOINTS,
                            f"a whole number from 1 to {MAX_CHECKPOINTS}", kind=int),
    )


def _read_yaml(path: Path) -> dict:
    """The yml file as a mapping."""
    import yaml

    check_size(path, MAX_TEXT_BYTES, "description (.yml)")
    try:
        spec = yaml.load(path.read_text(errors="replace"), Loader=BoundedLoader)
    except yaml.YAMLError as exc:
        raise SceneFolderError(f"{path}: not valid YAML ({clip(str(exc))})") from None
    if not isinstance(spec, dict):
        raise SceneFolderError(f"{path}: expected a mapping with a 'map:' block, got {type(spec).__name__}")
    return spec


def _read_origin(origin: Any, source: Path, field: str) -> tuple[float, float]:
    """``[x, y, ...]`` of the grids' corner, finite and within :data:`MAX_ORIGIN_M`."""
    ok = isinstance(origin, list) and len(origin) >= 2 and all(
        isinstance(v, int | float) and not isinstance(v, bool) and abs(v) <= MAX_ORIGIN_M for v in origin)
    if not ok:
        raise SceneFolderError(f"{source}: '{field}' must be a list [x, y, z] of numbers within +-{MAX_ORIGIN_M:g} m, "
                               f"got {quote(origin)}")
    return float(origin[0]), float(origin[1])


def read_meshes(folder: Path, sdf: Path) -> dict[str, Path]:
    """Mesh files of the ``walls`` and ``floor`` models in ``sdf``, checked to lie in ``folder`` and hold faces."""
    if not sdf.is_file():
        raise SceneFolderError(f"{sdf}: missing; a Racecar-Gym scene folder holds <track>.sdf with models walls, floor")
    check_size(sdf, MAX_TEXT_BYTES, "world (.sdf)")
    try:
        root = ET.parse(sdf).getroot()
    except ET.ParseError as exc:
        raise SceneFolderError(f"{sdf}: not valid SDF/XML ({clip(str(exc))})") from None
    meshes = {}
    for name in ("walls", "floor"):
        model = next((m for m in root.iter("model") if m.get("name") == name), None)
        uri = None if model is None else model.find(".//collision//mesh/uri")
        if uri is None or not (uri.text or "").strip():
            raise SceneFolderError(f"{sdf}: no model named {name!r} with a collision mesh <uri>")
        mesh = inside(folder, sdf.parent, uri.text, sdf, f"model {name!r} collision mesh <uri>")
        _check_obj(folder, mesh)
        meshes[name] = mesh
    return meshes


def _check_obj(folder: Path, mesh: Path) -> None:
    """Fail early (PyBullet would only print a warning) unless ``mesh`` is an OBJ file with vertices and faces.

    The material files it names (``mtllib``), and the textures those name (``map_...``), must lie in ``folder``:
    PyBullet reads them too.
    """
    if not mesh.is_file():
        raise SceneFolderError(f"{mesh}: mesh file missing (named in the scene's .sdf)")
    check_size(mesh, MAX_MESH_BYTES, "mesh")
    text = mesh.read_text(errors="replace")
    if "\nv " not in "\n" + text or "\nf " not in "\n" + text:
        raise SceneFolderError(f"{mesh}: not a Wavefront OBJ mesh with vertices and faces")
    for name in re.findall(r"^mtllib[ \t]+(.+?)\s*$", text, re.MULTILINE):
        mtl = inside(folder, mesh.parent, name, mesh, "mtllib")
        if mtl.is_file():
            check_size(mtl, MAX_TEXT_BYTES, "material (.mtl)")
            for texture in re.findall(r"^[ \t]*map_\w+.*?(\S+)\s*$", mtl.read_text(errors="replace"), re.MULTILINE):
                inside(folder, mtl.parent, texture, mtl, "texture map")


def read_maps(path: Path) -> dict[str, np.ndarray]:
    """``maps.npz``: the three grids Racecar-Gym uses, all 2-D and of one shape."""
    shapes = npz_headers(path, MAP_KEYS, MAX_MAP_CELLS,
                         "use a smaller or coarser grid (Racecar-Gym's tracks: about 2000 x 2000 cells)")
    if len(set(shapes.values())) != 1 or len(shapes["drivable_area"]) != 2:
        raise SceneFolderError(f"{path}: grids must be 2-D and of one shape, got {quote(shapes)}")
    maps = load_npz(path, MAP_KEYS)
    if not np.any(maps["drivable_area"] > 0):
        raise SceneFolderError(f"{path}: 'drivable_area' has no drivable pixel")
    return maps


def read_starting_grid(path: Path) -> np.ndarray:
    """``starts.npz``: ``data``, one start pose (x, y, z, roll, pitch, yaw) per car, as an (N, 6) float array."""
    shape = npz_headers(path, ("data",), MAX_START_POSES * 6, f"a starting grid holds up to {MAX_START_POSES} cars")["data"]
    if len(shape) != 2 or shape[0] < 1 or shape[1] != 6:
        raise SceneFolderError(f"{path}: 'data' must hold one row (x, y, z, roll, pitch, yaw) per car, shape (N, 6); "
                               f"got shape {quote(shape)}")
    poses = load_npz(path, ("data",))["data"].astype(np.float64)
    if not np.all(np.isfinite(poses)):
        raise SceneFolderError(f"{path}: 'data' holds NaN or infinite values")
    return poses


def grid_start(line: TrackCenterline, poses: np.ndarray, path: Path) -> tuple[float, float, float]:
    """Car 0's pose, which must lie in the lane facing forward, as (arc length, lateral, heading offset) on ``line``.

    Taken at the nearest vertex, from which the env rebuilds the pose to within half a point spacing (2.5 cm).
    """
    xy, yaw = poses[0, :2], float(poses[0, 5])
    i = line.nearest_index(xy)
    offset = xy - line.xy[i]
    lateral = float(offset @ line.normal[i])
    heading = float(np.arctan2(line.tangent[i, 1], line.tangent[i, 0]))
    dyaw = (yaw - heading + np.pi) % (2 * np.pi) - np.pi
    width = float(line.half_width[i])
    if abs(lateral) > width or abs(float(offset @ line.tangent[i])) > 0.5:
        raise SceneFolderError(f"{path}: car 0's start ({xy[0]:.2f}, {xy[1]:.2f}) is off the lane ({abs(lateral):.2f} m "
                               f"from its centre, half-width {width:.2f} m); fix 'data' or drop 'starting_grid'")
    if abs(dyaw) > np.pi / 2:
        raise SceneFolderError(f"{path}: car 0's start yaw {yaw:.2f} rad faces against the driving direction "
                               f"({heading:.2f} rad there); fix 'data' or drop 'starting_grid'")
    return float(line.s[i]), lateral, float(dyaw)


def centerline_from_maps(maps: dict[str, np.ndarray], resolution: float, origin: tuple[float, float],
                         bins: int = 600) -> TrackCenterline:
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
    last = last[_mid_corridor(clearance[rows[last], cols[last]])]
    if len(last) < 16:
        raise SceneFolderError(f"'norm_distance_from_start' spans only {len(last)} of {bins} progress bands; "
                               "it must rise from 0 at the start to 1 around the track")
    h = drivable.shape[0]
    xy = np.column_stack([origin[0] + (cols[last] + 0.5) * resolution, origin[1] + (h - rows[last] - 0.5) * resolution])
    xy = gaussian_filter1d(xy, 2.0, axis=0, mode="wrap")
    length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0, append=xy[:1]), axis=1)))
    if length > MAX_TRACK_M:
        raise SceneFolderError(f"the centre line is {length:,.0f} m long, over the {MAX_TRACK_M:,.0f} m limit; check "
                               "'resolution' (metres per pixel) and 'norm_distance_from_start'")
    width = gaussian_filter1d(clearance[rows[last], cols[last]], 2.0, mode="wrap")
    return TrackCenterline.from_points(xy, width)


def _mid_corridor(ridge: np.ndarray, window: int = 7, share: float = 0.9) -> np.ndarray:
    """Which ridge points lie mid-corridor: their wall clearance is near the best of the ``window`` bands around.

    A band cut short (Racecar-Gym's progress maps set the finish-line pixels to 1.0, leaving the first band only
    the pixels beside that line) has its ridge point off the middle, at a lower clearance; it is left out.
    """
    from scipy.ndimage import maximum_filter1d

    return ridge >= share * maximum_filter1d(ridge, window, mode="wrap")


def load_scene_folder(client: Any, folder: str | os.PathLike) -> Scene:
    """Load a Racecar-Gym scene folder into ``client``: walls and floor meshes, maps, centre line, ground texture."""
    folder = Path(folder).resolve()
    spec = read_spec(folder)
    meshes = read_meshes(folder, spec.sdf)
    maps = read_maps(spec.maps)
    poses = None if spec.starting_grid is None else read_starting_grid(spec.starting_grid)
    try:
        line = centerline_from_maps(maps, spec.resolution, spec.origin)
    except SceneFolderError as exc:
        raise SceneFolderError(f"{spec.maps}: {exc}") from None
    start = (0.0, 0.0, 0.0) if poses is None else grid_start(line, poses, spec.starting_grid)
    bodies = {name: _static_mesh_body(client, name, mesh) for name, mesh in meshes.items()}
    ground = draw_map_ground(maps["drivable_area"] > 0, line, spec.resolution, spec.origin)
    # The floor mesh keeps its plain colour (it has no texture coordinates); the cameras warp `ground` onto it.
    return Scene(floor=bodies["floor"], walls=bodies["walls"], line=line, name=folder.name, ground=ground,
                 grid_start=start, checkpoints=spec.checkpoints)


def _static_mesh_body(client: Any, name: str, mesh: Path) -> int:
    """A static PyBullet body of the OBJ ``mesh`` (concave collisions), coloured as the ``walls`` or the floor."""
    from avlib.envs.bullet import pybullet as p

    col = client.createCollisionShape(p.GEOM_MESH, fileName=str(mesh), flags=p.GEOM_FORCE_CONCAVE_TRIMESH)
    vis = client.createVisualShape(p.GEOM_MESH, fileName=str(mesh),
                                   rgbaColor=list(WALL_RGBA) if name == "walls" else [0.45, 0.45, 0.47, 1.0])
    if col < 0 or vis < 0:
        raise SceneFolderError(f"{mesh}: PyBullet could not build a shape from this mesh")
    return client.createMultiBody(0, col, vis)
