"""A recorded drive in VISTA 2.0's on-disk trace format: load, validate, decode, write.

A trace folder holds ``camera_front.avi`` (the video), ``camera_front.csv`` (frame number -> time, one header
line that VISTA skips), ``speed.csv`` (time, m/s), ``imu.csv`` (time in column 0, yaw rate in column 6),
``params.xml`` (calibration) and optionally ``video_labels.csv``. :meth:`Trace.load` applies VISTA's rules:
curvature = yaw rate / speed keeping |curvature| < 1/3, good frames need speed > 2.5 m/s and a matching label,
and good frames split into segments at time gaps of 0.2 s or more.

Example:
    >>> trace = Trace.load("data/traces/road1_dusk_glare")
    >>> trace.summary()["segments"], trace.frames((400, 640)).shape
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from avlib.envs.vista.camera import CAMERA_NAME, CameraParams, CameraParamsError
from avlib.envs.vista.tracefiles import TraceError, frame_cache, read_table, video_info, write_trace

__all__ = ["CameraParams", "Trace", "TraceError", "write_trace", "MIN_SPEED", "MAX_CURVATURE", "MAX_GAP_S",
           "MAX_SPEED", "MAX_YAW_RATE"]

MIN_SPEED = 2.5
"""m/s; slower frames are not good (VISTA ``min_speed``)."""
MAX_CURVATURE = 1.0 / 3.0
"""1/m; IMU samples with larger |curvature| are dropped before interpolation."""
MAX_GAP_S = 0.2
"""Good frames further apart than this start a new segment (``max_timestamp_diff_across_frames``)."""
MAX_SPEED = 100.0
"""m/s (360 km/h); a larger |speed| in ``speed.csv`` is a unit or logging error, refused by :meth:`Trace.load`."""
MAX_YAW_RATE = 10.0
"""rad/s; a larger |yaw rate| in ``imu.csv`` column 6 cannot come from a car (the curvature filter keeps < 1/3 1/m)."""
DEFAULT_LABELS = ("day|night", "dry|rain|snow", "local|residential|highway|unpaved|indoor", "stable", ".*", ".*")
"""VISTA's label filter: one regular expression per field of ``video_labels.csv`` after the timestamp."""


class Trace:
    """One validated trace folder. Build it with :meth:`Trace.load`."""

    def __init__(self, path: Path, camera: CameraParams, frame_times: np.ndarray, speed: np.ndarray,
                 imu_time: np.ndarray, yaw_rate: np.ndarray, label_ok: np.ndarray) -> None:
        from scipy.interpolate import interp1d

        self.path = path
        self.camera = camera
        self.frame_times = frame_times
        self._f_speed = interp1d(speed[:, 0], speed[:, 1], fill_value="extrapolate", assume_sorted=True)
        curvature = yaw_rate / np.maximum(self._f_speed(imu_time), 1e-10)
        keep = np.abs(curvature) < MAX_CURVATURE
        if keep.sum() < 2:
            raise TraceError(f"{path / 'imu.csv'}: fewer than 2 samples with |yaw rate / speed| < 1/3; "
                             "the curvature cannot be interpolated")
        self._f_curvature = interp1d(imu_time[keep], curvature[keep], fill_value="extrapolate", assume_sorted=True)
        self.good_frames = label_ok & (self.f_speed(frame_times) > MIN_SPEED)
        self.segments = _segments(frame_times, self.good_frames)

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        """Read and validate the trace folder ``path``.

        Raises:
            TraceError: a file is missing, empty, unreadable or inconsistent; the message names it.
        """
        path = Path(path)
        if not path.is_dir():
            raise TraceError(f"{path}: not a trace folder (it does not exist or is not a directory)")
        camera = _load_camera(path)
        frames = read_table(path / f"{CAMERA_NAME}.csv", min_cols=2, header_line=True)
        count, width, height = video_info(path / f"{CAMERA_NAME}.avi")
        _check_frames(path, frames, count)
        if (width, height) != (camera.width, camera.height):
            # VISTA resizes the calibration to the requested size anyway; note the mismatch by rescaling.
            camera = camera.resized(height, width)
        speed = read_table(path / "speed.csv", min_cols=2)
        imu = read_table(path / "imu.csv", min_cols=7)
        _check_physical(path / "speed.csv", speed[:, 1], "speed", MAX_SPEED, "m/s")
        _check_physical(path / "imu.csv", imu[:, 6], "yaw rate (column 6)", MAX_YAW_RATE, "rad/s")
        speed, imu = (_increasing(path / name, table) for name, table in (("speed.csv", speed), ("imu.csv", imu)))
        times = frames[:, 1].astype(np.float64)
        return cls(path, camera, times, speed, imu[:, 0], imu[:, 6], _label_mask(path, times))

    def f_speed(self, t: float | np.ndarray) -> np.ndarray:
        """Speed in m/s at time(s) ``t`` (linear, extrapolated beyond the recording)."""
        return self._f_speed(t)

    def f_curvature(self, t: float | np.ndarray) -> np.ndarray:
        """Path curvature in 1/m (positive = left) at time(s) ``t``."""
        return self._f_curvature(t)

    @property
    def num_frames(self) -> int:
        """Frames in the video (good or not)."""
        return int(self.frame_times.shape[0])

    def frames(self, size: tuple[int, int] | None = None) -> np.ndarray:
        """All video frames as a read-only (n, h, w, 3) uint8 RGB array (default: the recorded size).

        The video is decoded once and cached under ``data/cache``; the result is a memory map, so every
        environment and process reading the same trace shares one copy through the page cache.
        """
        size = (self.camera.height, self.camera.width) if size is None else (int(size[0]), int(size[1]))
        return frame_cache(self.path / f"{CAMERA_NAME}.avi", self.num_frames, size)

    def summary(self) -> dict:
        """Frames, duration, driven length and good segments (what ``avlib traces check`` prints)."""
        t = self.frame_times
        length = float(np.trapezoid(np.clip(self.f_speed(t), 0.0, None), t)) if t.size > 1 else 0.0
        return {"path": str(self.path), "frames": self.num_frames, "size": f"{self.camera.height}x{self.camera.width}",
                "duration_s": round(float(t[-1] - t[0]), 3), "length_m": round(length, 2),
                "good_frames": int(self.good_frames.sum()), "segments": len(self.segments),
                "segment_frames": [int(s.size) for s in self.segments]}

    def __repr__(self) -> str:
        return f"<Trace {self.path.name}: {self.num_frames} frames, {len(self.segments)} segments>"


def _load_camera(path: Path) -> CameraParams:
    xml = path / "params.xml"
    if not xml.is_file():
        raise TraceError(f"{xml}: missing (every trace needs its camera calibration)")
    try:
        camera = CameraParams.load(xml)
        camera.validate(str(xml))
    except CameraParamsError as exc:
        raise TraceError(str(exc)) from None
    return camera


def _check_physical(path: Path, values: np.ndarray, name: str, limit: float, unit: str) -> None:
    """Refuse a column whose magnitude exceeds what a car can do (``values`` come from the data rows)."""
    bad = np.flatnonzero(np.abs(values) > limit)
    if bad.size:
        raise TraceError(f"{path} data row {int(bad[0]) + 1}: {name} {values[bad[0]]:.6g} {unit} is outside "
                         f"+-{limit:g} {unit}; check the units of the file")


def _increasing(path: Path, table: np.ndarray) -> np.ndarray:
    """Rows in time order; a repeated time stamp (seen in real logs) keeps its first row."""
    dt = np.diff(table[:, 0])
    if np.any(dt < 0):
        raise TraceError(f"{path} data row {int(np.argmax(dt < 0)) + 2}: time goes backwards; column 0 must not decrease")
    table = table[np.r_[True, dt > 0]]
    if len(table) < 2:
        raise TraceError(f"{path}: fewer than 2 distinct times")
    return table


def _check_frames(path: Path, frames: np.ndarray, count: int) -> None:
    csv = path / f"{CAMERA_NAME}.csv"
    if frames.shape[0] != count:
        raise TraceError(f"{csv}: {frames.shape[0]} rows but {path / (CAMERA_NAME + '.avi')} has {count} frames; "
                         "they must match one to one")
    if not np.array_equal(frames[:, 0], np.arange(count)):
        raise TraceError(f"{csv}: frame numbers in column 0 must be 0, 1, ..., {count - 1}")
    if np.any(np.diff(frames[:, 1]) <= 0):
        bad = int(np.argmax(np.diff(frames[:, 1]) <= 0)) + 1
        raise TraceError(f"{csv}: times must increase strictly (frame {bad} is not after frame {bad - 1})")


def _label_mask(path: Path, times: np.ndarray) -> np.ndarray:
    """Frames whose ``video_labels.csv`` row passes VISTA's default filter (all frames without the file)."""
    labels = path / "video_labels.csv"
    if not labels.exists():
        return np.ones(times.shape, dtype=bool)
    stamps, ok = [], []
    lines = labels.read_text(errors="replace").splitlines()
    for lineno, line in enumerate(lines, 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = [f.strip() for f in line.split(",")]
        try:
            stamps.append(float(fields[0]))
        except ValueError:
            raise TraceError(f"{labels} line {lineno}: timestamp {fields[0]!r} is not a number "
                             "(VISTA reads this file without a header)") from None
        ok.append(len(fields) >= 7 and all(re.search(rx, f) for rx, f in zip(DEFAULT_LABELS, fields[1:7], strict=False)))
    if not stamps:
        raise TraceError(f"{labels}: no label rows; delete the file to use every frame")
    stamps_arr, ok_arr = np.asarray(stamps), np.asarray(ok)
    order = np.argsort(stamps_arr, kind="stable")
    stamps_arr, ok_arr = stamps_arr[order], ok_arr[order]
    # A frame takes the label row nearest in time; frames with no row within half a frame period are unlabelled.
    idx = np.clip(np.searchsorted(stamps_arr, times), 1, max(len(stamps_arr) - 1, 1))
    left = np.clip(idx - 1, 0, len(stamps_arr) - 1)
    right = np.clip(idx, 0, len(stamps_arr) - 1)
    nearest = np.where(np.abs(times - stamps_arr[left]) <= np.abs(stamps_arr[right] - times), left, right)
    tol = 0.5 * float(np.median(np.diff(times))) if times.size > 1 else 1e-3
    return ok_arr[nearest] & (np.abs(stamps_arr[nearest] - times) <= tol)


def _segments(times: np.ndarray, good: np.ndarray) -> list[np.ndarray]:
    """Good frame indices split where consecutive good frames are >= MAX_GAP_S apart (no empty segments)."""
    idx = np.flatnonzero(good)
    if idx.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(times[idx]) >= MAX_GAP_S) + 1
    return [seg for seg in np.split(idx, cuts) if seg.size > 0]
