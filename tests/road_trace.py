"""A small VISTA-format trace of a flat textured road, drawn analytically (for tests and quick checks).

The full recorder (``avlib.envs.vista.recorder``) renders a 3-D world with PyBullet; this one needs nothing
but numpy and OpenCV: every pixel below the horizon is intersected with the ground plane of the camera
model (height and pitch from the calibration) and coloured by a road texture (asphalt grain, dashed centre
line, solid edge lines, grass verges); pixels above get a sky gradient. The world is exactly one plane,
so FIXED_PLANE synthesis of it is exact up to resampling: a fair input for comparing two synthesizers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.dynamics import integrate_path
from avlib.envs.vista.tracefiles import write_trace


def _texture(x: np.ndarray, y: np.ndarray, grain: np.ndarray) -> np.ndarray:
    """RGB of ground points (x along the road, y to the left of its centre), float (..., 3)."""
    g = grain[(np.floor(x * 8.0).astype(np.int64) % 256), (np.floor(y * 8.0).astype(np.int64) % 256)]
    asphalt = (np.array([88.0, 88.0, 92.0]) + 35.0 * g[..., None])
    grass = np.array([60.0, 110.0, 45.0]) + 40.0 * g[..., None]
    paint = np.array([235.0, 235.0, 225.0])
    out = np.where((np.abs(y) < 4.0)[..., None], asphalt, grass)
    dashes = (np.abs(y) < 0.08) & ((x % 6.0) < 3.0)
    edges = np.abs(np.abs(y) - 3.6) < 0.08
    return np.where((dashes | edges)[..., None], paint, out)


def render_frame(camera: CameraParams, pose: tuple[float, float, float], road_y: float, grain: np.ndarray) -> np.ndarray:
    """The RGB view (h, w, 3) uint8 from ``pose`` (x, y, heading) over a straight road along +x at ``y=road_y``."""
    h, w = camera.height, camera.width
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    # Rays in car axes (forward, left, up) for a camera pitched down by ``pitch``.
    xn, yn = (u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy
    c, s = np.cos(camera.pitch), np.sin(camera.pitch)
    fwd, left, up = c - s * yn, -xn, -s - c * yn
    ground = up < -1e-6
    t = np.where(ground, camera.height_m / np.maximum(-up, 1e-6), 0.0)
    px, py, heading = pose
    ch, sh = np.cos(heading), np.sin(heading)
    gx = px + t * (ch * fwd - sh * left)
    gy = py + t * (sh * fwd + ch * left) - road_y
    img = _texture(gx, gy, grain)
    # Far ground fades into haze, as a real camera's does; it also keeps the horizon free of aliasing.
    haze = np.clip(t / 250.0, 0.0, 1.0)[..., None]
    img = img * (1.0 - haze) + np.array([190.0, 200.0, 210.0]) * haze
    sky = np.array([120.0, 160.0, 220.0]) + (v / h)[..., None] * np.array([70.0, 50.0, 0.0])
    return np.clip(np.where(ground[..., None], img, sky), 0, 255).astype(np.uint8)


def write_road_trace(out_dir: str | Path, seconds: float = 4.0, size: tuple[int, int] = (400, 640), speed: float = 10.0,
                     curvature: float = 0.0, fps: float = 30.0, seed: int = 0) -> Path:
    """Record a drive at constant ``speed`` and ``curvature`` starting on the road centre; return the folder.

    Frames are rendered from the path VISTA integrates from the written speed and yaw rate, so the trace's
    own dynamics reproduce the recorded poses.
    """
    n = int(round(seconds * fps))
    times = 1627300000.0 + np.arange(n) / fps
    speeds = np.full(n, float(speed))
    yaw_rates = np.full(n, float(curvature * speed))
    poses = integrate_path(times, speeds, np.full(n, float(curvature)))
    camera = CameraParams.rig(*size)
    grain = np.random.default_rng(seed).random((256, 256))
    frames = (render_frame(camera, tuple(p), 0.0, grain) for p in poses)
    return write_trace(out_dir, frames, times, speeds, yaw_rates, camera)
