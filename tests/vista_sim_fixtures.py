"""Ground-truth views of a flat straight road, ray-cast independently of the simulator's homographies.

A world that is exactly one plane is the case where FIXED_PLANE synthesis is exact, so these views are the
oracle for the synthesis geometry tests. The road runs along +x with its centre on y = 0; lane lines (white,
``LINE_WIDTH`` wide) at y = +-``LINE_Y``, textured asphalt between, grass beyond ``GRASS_Y``, and a sky
patterned by direction (at infinity, where the rotation-only homography is exact).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.trace import write_trace

LINE_Y = 1.75
LINE_WIDTH = 0.2
GRASS_Y = 2.6


def _texture(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    asphalt = 95 + 20 * np.sin(1.3 * x) * np.sin(0.9 * y) + 12 * np.sin(3.1 * x + 1.7 * y)
    rgb = np.stack([asphalt, asphalt, asphalt + 6], -1)
    grass = np.stack([60 + 15 * np.sin(0.7 * x), 120 + 20 * np.sin(0.5 * x + y), 50 + 0 * x], -1)
    rgb = np.where((np.abs(y) > GRASS_Y)[..., None], grass, rgb)
    line = np.abs(np.abs(y) - LINE_Y) < LINE_WIDTH / 2
    return np.where(line[..., None], 235.0, rgb)


def plane_view(camera: CameraParams, pose: tuple[float, float, float], supersample: int = 3) -> np.ndarray:
    """The true uint8 RGB view of the flat road world from a car at ``pose`` = (x, y, heading)."""
    h, w, k = camera.height, camera.width, supersample
    # Sample positions of a k x k grid inside every pixel (pixel centres at integer coordinates).
    v, u = np.meshgrid((np.arange(h * k) + 0.5) / k - 0.5, (np.arange(w * k) + 0.5) / k - 0.5, indexing="ij")
    dx, dy = (u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy
    th = camera.pitch
    # Camera axes in car axes (forward, left, up): x = -left, y = down-and-back, z = forward-and-down.
    fwd = -dy * math.sin(th) + math.cos(th)
    left = -dx
    up = -dy * math.cos(th) - math.sin(th)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    t = camera.height_m / np.maximum(-up, 1e-9)
    gx = pose[0] + t * (c * fwd - s * left)
    gy = pose[1] + t * (s * fwd + c * left)
    ground = _texture(gx, gy)
    # The sky is infinitely far: its colour depends on the ray's direction only (azimuth, elevation).
    azimuth = np.arctan2(s * fwd + c * left, c * fwd - s * left)
    elevation = np.arctan2(up, np.hypot(fwd, left))
    band = 25 * np.sin(40 * azimuth) * np.cos(8 * elevation)
    sky = np.stack([120 + band, 170 - 60 * elevation + 0.5 * band, 230 - 0.5 * band], -1)
    img = np.where((up < -1e-6)[..., None], ground, sky)
    return np.clip(img.reshape(h, k, w, k, 3).mean((1, 3)), 0, 255).round().astype(np.uint8)


def write_plane_trace(out: Path, n: int = 60, size: tuple[int, int] = (100, 160), speed: float = 12.0,
                      fps: float = 30.0) -> Path:
    """A trace of the flat road driven straight down its centre at ``speed`` (RIG calibration at ``size``)."""
    camera = CameraParams.rig(*size)
    times = 1627300000.0 + np.arange(n) / fps
    frames = (plane_view(camera, (speed * i / fps, 0.0, 0.0), supersample=2) for i in range(n))
    return write_trace(out, frames, times, np.full(n, speed), np.zeros(n), camera)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio in dB of two uint8 images."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * math.log10(255.0 ** 2 / mse)


@pytest.fixture(scope="module")
def plane_trace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 96 m straight drive at 12 m/s (240 frames, 100x160): room for the obstacle and 5 s of road ahead.

    Import with ``from vista_sim_fixtures import plane_cache, plane_trace  # noqa: F401``; ``plane_cache`` (use it
    as ``autouse`` through a module fixture or directly) keeps the frame cache in the temporary folder.
    """
    from avlib import paths

    root = tmp_path_factory.mktemp("plane")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(paths, "DATA", root / "data")
        yield write_plane_trace(root / "plane", n=240)


@pytest.fixture
def plane_cache(plane_trace: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The frame cache of :func:`plane_trace` in its temporary folder; returns the trace."""
    from avlib import paths

    monkeypatch.setattr(paths, "DATA", plane_trace.parent / "data")
    return plane_trace
