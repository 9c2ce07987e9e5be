"""Tiny VISTA traces for tests (shared by the trace, recorder, synthesis and env tests).

Import the fixtures into a test module with ``from vista_fixtures import frame_cache_dir, tiny_trace  # noqa: F401``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from avlib.envs.vista.trace import CameraParams, write_trace

TINY = (100, 160)
"""(h, w) of test traces: the RIG calibration scaled down, ROI 22x51."""


def pattern_frames(n: int, size: tuple[int, int] = TINY, seed: int = 0) -> np.ndarray:
    """``n`` smooth, distinct RGB frames (gradients plus a moving bar), friendly to MJPG."""
    h, w = size
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:h, 0:w]
    frames = np.empty((n, h, w, 3), np.uint8)
    for i in range(n):
        base = np.stack([xx * 255 // max(w - 1, 1), yy * 255 // max(h - 1, 1), np.full_like(xx, 40 + 4 * (i % 50))], -1)
        bar = (np.abs(xx - (i * 7) % w) < 6)[..., None]
        frames[i] = np.where(bar, np.array([250, 250, 250]), base).astype(np.uint8)
    return np.clip(frames.astype(np.int16) + rng.integers(-2, 3, frames.shape), 0, 255).astype(np.uint8)


def write_tiny_trace(out: Path, n: int = 30, size: tuple[int, int] = TINY, speed: float | np.ndarray = 10.0,
                     yaw_rate: float | np.ndarray = 0.0, fps: float = 30.0, labels: bool = False) -> Path:
    """A trace of ``n`` pattern frames at ``size``: constant (or given) speed and yaw rate, RIG calibration."""
    times = 1627300000.0 + np.arange(n) / fps
    speeds = np.broadcast_to(np.asarray(speed, float), (n,)).copy()
    yaw = np.broadcast_to(np.asarray(yaw_rate, float), (n,)).copy()
    rows = [("day", "dry", "local", "stable", "forward", "test")] * n if labels else None
    return write_trace(out, iter(pattern_frames(n, size)), times, speeds, yaw, CameraParams.rig(*size), labels=rows)


@pytest.fixture
def frame_cache_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Redirect the decoded-frame cache (``avlib.paths.DATA / 'cache'``) into the test's temporary folder."""
    from avlib import paths

    data = tmp_path / "data"
    monkeypatch.setattr(paths, "DATA", data)
    return data / "cache"


@pytest.fixture
def tiny_trace(tmp_path: Path, frame_cache_dir: Path) -> Path:
    """A 30-frame 100x160 trace driving straight at 10 m/s."""
    return write_tiny_trace(tmp_path / "tiny")


def record_tiny_trace(out: Path, road: int | str = "straight", seconds: float = 1.0, size: tuple[int, int] = TINY,
                      lighting: str = "noon", reverse: bool = False, seed: int = 0) -> Path:
    """A real recording through the 3-D world (``avlib_world.json`` included), small enough for tests."""
    from avlib.envs.vista.recorder import record_trace

    return record_trace(out, road=road, reverse=reverse, lighting=lighting, seconds=seconds, size=size, seed=seed)


@pytest.fixture(scope="session")
def recorded_straight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One 1 s recording on the straight road at 100x160, shared by the tests of a session (read it, don't edit)."""
    return record_tiny_trace(tmp_path_factory.mktemp("recorded") / "straight")


FOREIGN_PARAMS = """<?xml version="1.0"?>
<RIG>
  <SENSORS>
    <CAMERA Name="camera_front">
      <PROPERTY Name="width" Value="{w}"/>
      <PROPERTY Name="height" Value="{h}"/>
      <PROPERTY Name="fx" Value="{fx}"/>
      <PROPERTY Name="fy" Value="{fy}"/>
      <PROPERTY Name="cx" Value="{cx}"/>
      <PROPERTY Name="cy" Value="{cy}"/>
      <PROPERTY Name="distortion" Value="0,0,0,0,0"/>
      <PROPERTY Name="quaternion" Value="0.0,0.0,-0.0436194,0.9990482"/>
      <PROPERTY Name="position" Value="0,1.7653,0"/>
      <PROPERTY Name="roi" Value="{roi}"/>
      <PROPERTY Name="roi_angle" Value="0"/>
    </CAMERA>
  </SENSORS>
</RIG>
"""
"""A ``params.xml`` as another tool writes it: upper-case tags, VISTA's comma-separated vectors."""


def write_foreign_trace(out: Path, seconds: float = 2.0, size: tuple[int, int] = (600, 960), speed: float = 10.0,
                        fps: float = 30.0, seed: int = 0) -> Path:
    """A VISTA-format trace written straight from the format (not by avlib's writer): the RIG calibration at
    ``size`` (principal point off-centre: 498.4, 285.7 at 600x960), an MJPG ``camera_front.avi`` of a flat
    textured road driven straight at ``speed``, ``camera_front.csv`` (``#frame_num,ros_time``) and headerless
    ``speed.csv`` / ``imu.csv`` (yaw rate in column 6)."""
    import cv2
    from road_trace import render_frame

    h, w = size
    s = w / 960.0, h / 600.0
    cam = CameraParams(width=w, height=h, fx=262.242074 * s[0], fy=261.700119 * s[1], cx=498.437823 * s[0],
                       cy=285.741420 * s[1])
    out.mkdir(parents=True, exist_ok=True)
    roi = ",".join(str(int(v * f)) for v, f in zip((270, 264, 405, 729), (s[1], s[0], s[1], s[0]), strict=True))
    (out / "params.xml").write_text(FOREIGN_PARAMS.format(w=w, h=h, fx=cam.fx, fy=cam.fy, cx=cam.cx, cy=cam.cy, roi=roi))
    n = int(round(seconds * fps))
    times = 1627300000.0 + np.arange(n) / fps
    grain = np.random.default_rng(seed).random((256, 256))
    video = cv2.VideoWriter(str(out / "camera_front.avi"), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    for i in range(n):
        video.write(render_frame(cam, (speed * i / fps, 0.0, 0.0), 0.0, grain)[..., ::-1].copy())
    video.release()
    lines = ["#frame_num,ros_time"] + [f"{i},{t:.6f}" for i, t in enumerate(times)]
    (out / "camera_front.csv").write_text("\n".join(lines) + "\n")
    (out / "speed.csv").write_text("".join(f"{t:.6f},{speed}\n" for t in times))
    (out / "imu.csv").write_text("".join(f"{t:.6f},0,0,9.81,0,0,0,0,0,0,1\n" for t in times))
    return out
