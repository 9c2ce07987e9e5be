"""A generated car mesh pack in the layout VISTA's ``MeshLib`` reads (the official carpack01 is not shipped).

Layout: ``mesh_dir/<car>/<car>.obj`` (+ ``.mtl`` and part textures) and the body paints
``<car>{Black,Blue,Green,Red,White,Yellow,Grey}.png`` beside it. MeshLib loads each OBJ as a scene of one mesh
per material, rescales the car to 2 m width, treats the sub-mesh with the most triangles as the body (so the
body is subdivided to stay the largest) and swaps one of the paints in as the body texture, reversing the
channels of every texture (so each is written as 3-channel RGB, and the non-body ones grey). Car axes in the
file: x across, y up, z along the car; MeshLib recentres and turns it.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avlib import paths

PAINTS = {"Black": (25, 25, 28), "Blue": (30, 60, 150), "Green": (40, 110, 60), "Red": (160, 30, 30),
          "White": (225, 225, 220), "Yellow": (210, 180, 40), "Grey": (120, 122, 125)}
"""MeshLib's body colour names and the RGB we paint them."""


@dataclass(frozen=True)
class CarShape:
    """Proportions of one generated car, metres before MeshLib's rescale to 2 m width."""

    name: str
    length: float
    width: float
    body_height: float
    cabin_height: float
    cabin_start: float
    """Cabin rear edge as a fraction of the length from the back."""
    cabin_end: float
    wheel_radius: float = 0.34


SHAPES = (
    CarShape("avsedan", 4.75, 1.90, 0.75, 0.55, 0.22, 0.70),
    CarShape("avhatch", 4.25, 1.70, 0.78, 0.62, 0.12, 0.66),
    CarShape("avsuv", 4.90, 1.96, 0.95, 0.72, 0.10, 0.72, wheel_radius=0.40),
)
"""The cars of the default pack. Each is 2.5 times as long as wide, so after MeshLib's rescale to 2 m width
every car (the ego's footprint comes from a mesh too) is avlib's 5 m x 2 m."""


def _uv(vertices: np.ndarray) -> np.ndarray:
    """Planar texture coordinates: side view (z along u, y along v), enough for near-uniform paints."""
    lo, hi = vertices.min(0), vertices.max(0)
    span = np.maximum(hi - lo, 1e-6)
    return np.stack([(vertices[:, 2] - lo[2]) / span[2], (vertices[:, 1] - lo[1]) / span[1]], axis=1)


def _textured(mesh, image):  # noqa: ANN001, ANN202
    import trimesh

    material = trimesh.visual.material.SimpleMaterial(image=image)
    mesh.visual = trimesh.visual.TextureVisuals(uv=_uv(np.asarray(mesh.vertices)), material=material)
    return mesh


def _solid(rgb: tuple[int, int, int], size: int = 16, shade: float = 0.0):  # noqa: ANN202
    """An RGB PIL image of one colour with a vertical shading ramp (``shade`` = darkening at the bottom)."""
    from PIL import Image

    ramp = 1.0 - shade * np.linspace(0.0, 1.0, size)[::-1, None, None]
    pixels = np.clip(np.asarray(rgb, float)[None, None] * ramp, 0, 255).astype(np.uint8)
    return Image.fromarray(np.broadcast_to(pixels, (size, size, 3)).copy(), "RGB")


def car_scene(shape: CarShape, body_rgb: tuple[int, int, int] = PAINTS["Grey"]):  # noqa: ANN201
    """The trimesh ``Scene`` of one car: body (lower box + cabin), glass band and four wheels."""
    import trimesh

    L, W, r = shape.length, shape.width, shape.wheel_radius
    lower = trimesh.creation.box((W, shape.body_height, L))
    lower.apply_translation((0.0, r * 0.6 + shape.body_height / 2, 0.0))
    cab_len = (shape.cabin_end - shape.cabin_start) * L
    cab_z = (shape.cabin_start + shape.cabin_end) / 2 * L - L / 2
    cab_y = r * 0.6 + shape.body_height + shape.cabin_height / 2
    cabin = trimesh.creation.box((W * 0.86, shape.cabin_height, cab_len))
    cabin.apply_translation((0.0, cab_y, cab_z))
    body = trimesh.util.concatenate([lower, cabin])
    for _ in range(3):  # more triangles than the wheels: MeshLib picks the body by triangle count
        body = body.subdivide()
    glass = trimesh.creation.box((W * 0.88, shape.cabin_height * 0.55, cab_len * 0.92))
    glass.apply_translation((0.0, cab_y + shape.cabin_height * 0.08, cab_z))
    wheels = []
    for sx in (-1.0, 1.0):
        for sz in (-1.0, 1.0):
            wheel = trimesh.creation.cylinder(radius=r, height=0.25, sections=12)
            wheel.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, (0, 1, 0)))
            wheel.apply_translation((sx * (W / 2 - 0.13), r, sz * L * 0.32))  # inside the body's width
            wheels.append(wheel)
    scene = trimesh.Scene()
    scene.add_geometry(_textured(body, _solid(body_rgb, shade=0.35)), geom_name="body")
    # Grey (R = G = B) glass and tyres: MeshLib reverses the channels of every non-body texture in place at
    # each reset, so a tinted texture would alternate colours between episodes and break seeding.
    scene.add_geometry(_textured(glass, _solid((36, 36, 36))), geom_name="glass")
    scene.add_geometry(_textured(trimesh.util.concatenate(wheels), _solid((18, 18, 18))), geom_name="wheels")
    return scene


def _write_car(folder: Path, shape: CarShape) -> None:
    from trimesh.exchange.obj import export_obj

    folder.mkdir(parents=True)
    text, files = export_obj(car_scene(shape), include_texture=True, return_texture=True, mtl_name=f"{shape.name}.mtl")
    (folder / f"{shape.name}.obj").write_text(text)
    for name, data in files.items():
        (folder / name).write_bytes(data)
    for colour, rgb in PAINTS.items():
        _solid(rgb, size=64, shade=0.35).save(folder / f"{shape.name}{colour}.png")


def write_mesh_pack(mesh_dir: str | Path, shapes: tuple[CarShape, ...] = SHAPES) -> Path:
    """Write the car pack into ``mesh_dir`` (replacing it) and return it.

    The pack is built in a temporary sibling folder and moved into place, so a reader never sees half a pack.
    """
    mesh_dir = Path(mesh_dir)
    mesh_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=mesh_dir.parent, prefix=f".{mesh_dir.name}."))
    try:
        for shape in shapes:
            _write_car(tmp / shape.name, shape)
        if mesh_dir.exists():
            shutil.rmtree(mesh_dir)
        tmp.rename(mesh_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return mesh_dir


def default_mesh_dir() -> Path:
    """Where the environment keeps its generated pack (``data/cache/vista_carpack``), written on first use."""

    mesh_dir = paths.DATA / "cache" / "vista_carpack"
    if not all((mesh_dir / s.name / f"{s.name}.obj").exists() for s in SHAPES):
        write_mesh_pack(mesh_dir)
    return mesh_dir
