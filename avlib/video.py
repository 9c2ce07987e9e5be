"""Videos of rendered frames (evaluation rollouts, demo laps): GIF or MP4, written atomically."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from avlib.io import atomic_open, new_file_mode

VIDEO_SUFFIXES = (".gif", ".mp4")


def _check_frames(frames: Sequence[np.ndarray], path: Path) -> np.ndarray:
    if len(frames) == 0:
        raise ValueError(f"{path}: no frames to write; render the rollout with render_mode='rgb_array'")
    stack = [np.asarray(f) for f in frames]
    first = stack[0].shape
    for i, f in enumerate(stack):
        if f.shape != first or f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"{path}: frame {i} has shape {f.shape}; every frame must be HxWx3 like frame 0 {first}")
    arr = np.stack(stack)
    if arr.dtype != np.uint8:
        if np.issubdtype(arr.dtype, np.floating) and arr.size and arr.max() <= 1.0:
            arr = arr * 255.0  # frames in [0, 1]
        arr = np.clip(np.rint(arr), 0, 255).astype(np.uint8)
    return arr


def write_video(frames: Sequence[np.ndarray], path: str | Path, fps: float = 30.0) -> Path:
    """Write RGB frames (HxWx3, uint8 or floats in [0, 1]) as a GIF or MP4, atomically.

    GIF goes through imageio (always available); MP4 through OpenCV's ``mp4v`` encoder.

    Args:
        frames: the frames of one rollout, in order.
        path: output file; its suffix (``.gif`` or ``.mp4``) picks the format.
        fps: playback rate (the simulators render at 30 Hz).

    Returns:
        ``path``.
    """
    path = Path(path)
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise ValueError(f"{path}: video suffix must be one of {', '.join(VIDEO_SUFFIXES)}")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: {fps!r} must be a positive number")
    arr = _check_frames(frames, path)
    if path.suffix.lower() == ".gif":
        import imageio.v3 as iio

        data = iio.imwrite("<bytes>", arr, extension=".gif", duration=1000.0 / fps, loop=0)
        with atomic_open(path, "wb") as fh:
            fh.write(data)
        return path
    _write_mp4(arr, path, fps)
    return path


def _write_mp4(arr: np.ndarray, path: Path, fps: float) -> None:
    import cv2

    path.parent.mkdir(parents=True, exist_ok=True)

    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".mp4")
    os.fchmod(fd, new_file_mode())  # as open() would, not mkstemp's private 0600
    os.close(fd)
    try:
        writer = cv2.VideoWriter(tmp, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (arr.shape[2], arr.shape[1]))
        if not writer.isOpened():
            raise ValueError(f"{path}: this OpenCV build cannot encode MP4; write a .gif instead")
        for frame in arr:
            writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        writer.release()
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


