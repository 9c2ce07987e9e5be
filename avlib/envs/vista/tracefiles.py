"""The files of a VISTA trace: CSV tables, the MJPG video, the decoded-frame cache, and the writer."""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from avlib import paths
from avlib.envs.vista.camera import CAMERA_NAME, CameraParams
from avlib.folders import TMP_SUFFIX, make_temporary
from avlib.io import atomic_open, output_error, write_text
from avlib.schema import quote


class TraceError(ValueError):
    """A trace folder is broken; the message names the file and the problem."""


def read_table(path: Path, min_cols: int, header_line: bool = False) -> np.ndarray:
    """A numeric CSV as a float64 (rows, cols) array; lines starting with ``#`` are comments.

    Args:
        path: the file.
        min_cols: columns every row needs.
        header_line: the first line is a header VISTA skips unread (``camera_front.csv``); it must not be data.
    """
    if not path.is_file():
        raise TraceError(f"{path}: missing")
    lines = path.read_text(errors="replace").splitlines()
    start = 0
    if header_line:
        if not lines:
            raise TraceError(f"{path}: empty")
        if _is_numeric(lines[0]):
            raise TraceError(f"{path} line 1: {quote(lines[0])} is data, but VISTA skips the first line as a header; "
                             "add a header line such as '#frame_num,ros_time'")
        start = 1
    rows = []
    for lineno, line in enumerate(lines[start:], start + 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        fields = line.split(",")
        if len(fields) < min_cols:
            raise TraceError(f"{path} line {lineno}: {len(fields)} columns, need at least {min_cols}")
        try:
            # Only the columns avlib (and VISTA) use must be numbers; real logs carry extra ones.
            values = [float(f) for f in fields[:min_cols]]
        except ValueError:
            raise TraceError(f"{path} line {lineno}: {quote(line.strip())} is not numeric "
                             "(VISTA reads it as a NaN row; a header line must start with '#')") from None
        if not np.all(np.isfinite(values)):
            raise TraceError(f"{path} line {lineno}: NaN or infinite value in {quote(line.strip())}; "
                             "every value must be a finite number")
        rows.append(values)
    if len(rows) < 2:
        raise TraceError(f"{path}: {len(rows)} data rows; a trace needs at least 2")
    return np.asarray(rows, dtype=np.float64)


def _is_numeric(line: str) -> bool:
    try:
        [float(f) for f in line.split(",")]
    except ValueError:
        return False
    return bool(line.strip())


def video_info(path: Path) -> tuple[int, int, int]:
    """(frames, width, height) of the video, after checking that every frame decodes.

    Frames are decoded without being kept (``grab``), so the check costs about a millisecond per frame.
    """
    import cv2

    if not path.is_file():
        raise TraceError(f"{path}: missing")
    if path.stat().st_size == 0:
        raise TraceError(f"{path}: empty file")
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # a broken frame is reported below, not by FFmpeg's log
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise TraceError(f"{path}: not a readable video (OpenCV cannot open it)")
        count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        width, height = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        decoded = _decodable_frames(cap, count)
    finally:
        cap.release()
    if decoded == 0 or count <= 0:
        raise TraceError(f"{path}: holds no decodable frame")
    if decoded != count:
        raise TraceError(f"{path}: only {decoded} of its {count} frames decode (truncated or corrupt video); "
                         "re-record or re-export the video")
    return count, width, height


def _decodable_frames(cap, count: int) -> int:
    """Frames that decode in order, reading at most one beyond ``count`` (the header's frame count)."""
    decoded = 0
    while decoded <= count and cap.grab():
        decoded += 1
    return decoded


def _cache_file(video: Path, size: tuple[int, int]) -> Path:
    stat = video.stat()
    folder = hashlib.sha1(str(video.resolve()).encode()).hexdigest()[:8]
    key = f"{stat.st_size}|{stat.st_mtime_ns}"
    digest = hashlib.sha1(key.encode()).hexdigest()[:12]
    return paths.DATA / "cache" / "frames" / f"{video.parent.name}-{folder}-{size[0]}x{size[1]}-{digest}.npy"


def frame_cache(video: Path, count: int, size: tuple[int, int]) -> np.ndarray:
    """Decoded RGB frames of ``video`` at ``size`` (h, w), cached as ``.npy`` and returned memory-mapped."""
    cache = _cache_file(video, size)
    if not cache.exists():
        _decode_to(video, count, size, cache)  # an unwritable cache folder: OutputError naming it
        # A re-recorded trace leaves its old decoded copy behind (gigabytes at 400x640): drop it.
        stem = cache.name.rsplit("-", 1)[0]
        for old in cache.parent.glob(f"{stem}-*.npy"):
            if old != cache:
                with contextlib.suppress(OSError):
                    old.unlink()
    return np.load(cache, mmap_mode="r")


def _decode_to(video: Path, count: int, size: tuple[int, int], cache: Path) -> None:
    import cv2

    h, w = size
    header = {"descr": np.lib.format.dtype_to_descr(np.dtype(np.uint8)), "fortran_order": False, "shape": (count, h, w, 3)}
    cap = cv2.VideoCapture(str(video))
    try:
        # Streamed frame by frame into the atomic file, so a long trace never has to fit in memory twice.
        with atomic_open(cache, "wb") as fh:
            np.lib.format.write_array_header_1_0(fh, header)
            for i in range(count):
                ok, bgr = cap.read()
                if not ok:
                    raise TraceError(f"{video}: frame {i} of {count} does not decode (truncated or corrupt video)")
                if bgr.shape[:2] != (h, w):
                    bgr = cv2.resize(bgr, (w, h), interpolation=cv2.INTER_AREA)
                fh.write(np.ascontiguousarray(bgr[:, :, ::-1]).tobytes())
    finally:
        cap.release()


def write_trace(out_dir: str | Path, frames_rgb_iter: Iterable[np.ndarray], times: np.ndarray, speeds: np.ndarray,
                yaw_rates: np.ndarray, camera: CameraParams, labels: Sequence[Sequence[str]] | None = None,
                quality: int = 95, extra_files: dict[str, str] | None = None) -> Path:
    """Write a trace folder in VISTA's format; the folder appears complete or not at all.

    Args:
        out_dir: the trace folder to create (replaced if it exists).
        frames_rgb_iter: one (h, w, 3) uint8 RGB frame per entry of ``times``, at the camera's size.
        times: frame times in s (strictly increasing); speed and IMU samples share them.
        speeds: m/s per frame. yaw_rates: rad/s per frame (positive = left).
        camera: the calibration written to ``params.xml``.
        labels: optional 6 label fields per frame (time_of_day, weather, road_type, maneuver, direction, tag).
        quality: MJPG quality (0-100).
        extra_files: more text files to place in the folder (name -> content), e.g. ``avlib_world.json``.

    Returns:
        ``out_dir`` as a Path.
    """
    out = Path(out_dir)
    times, speeds, yaw_rates = (np.asarray(a, dtype=np.float64) for a in (times, speeds, yaw_rates))
    if not (times.shape == speeds.shape == yaw_rates.shape and times.ndim == 1 and times.size >= 2):
        raise ValueError(f"write_trace: times, speeds and yaw_rates must be equal 1-D arrays of >= 2 samples, got "
                         f"{times.shape}, {speeds.shape}, {yaw_rates.shape}")
    try:
        tmp = make_temporary(out.parent, out.name)
    except OSError as exc:
        raise output_error(out, exc) from None
    try:
        fps = float(np.clip(1.0 / np.median(np.diff(times)), 1.0, 1000.0))
        n = _write_video(tmp / f"{CAMERA_NAME}.avi", frames_rgb_iter, camera, quality, fps)
        if n != times.size:
            raise ValueError(f"write_trace: {n} frames given for {times.size} times")
        _write_tables(tmp, times, speeds, yaw_rates, labels)
        camera.save(tmp / "params.xml")
        for name, text in (extra_files or {}).items():
            write_text(tmp / name, text)
        _share(tmp)
        _replace_dir(tmp, out)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        if exc.errno is None:
            raise
        raise output_error(out, exc) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def _write_video(path: Path, frames: Iterable[np.ndarray], camera: CameraParams, quality: int, fps: float) -> int:
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (camera.width, camera.height))
    if not writer.isOpened():
        raise OSError(f"{path}: OpenCV cannot open an MJPG writer")
    writer.set(cv2.VIDEOWRITER_PROP_QUALITY, float(quality))
    n = 0
    try:
        for frame in frames:
            if frame.shape != (camera.height, camera.width, 3) or frame.dtype != np.uint8:
                raise ValueError(f"write_trace: frame {n} is {frame.shape} {frame.dtype}, "
                                 f"expected ({camera.height}, {camera.width}, 3) uint8")
            writer.write(np.ascontiguousarray(frame[:, :, ::-1]))
            n += 1
    finally:
        writer.release()
    return n


def _write_tables(folder: Path, times: np.ndarray, speeds: np.ndarray, yaw_rates: np.ndarray,
                  labels: Sequence[Sequence[str]] | None) -> None:
    n = times.size
    # camera_front.csv: VISTA skips its first line; speed.csv and imu.csv are read with no skip, so their
    # headers start with '#' (numpy's comment marker) or VISTA would read a NaN row.
    rows = "\n".join(f"{i},{t:.6f}" for i, t in enumerate(times))
    write_text(folder / f"{CAMERA_NAME}.csv", "#frame_num,ros_time\n" + rows + "\n")
    speed = "\n".join(f"{t:.6f},{v:.6f}" for t, v in zip(times, speeds, strict=True))
    write_text(folder / "speed.csv", "# time,speed\n" + speed + "\n")
    imu = "\n".join(f"{t:.6f},0.0,0.0,9.81,0.0,0.0,{r:.8f},0.0,0.0,0.0,1.0" for t, r in zip(times, yaw_rates, strict=True))
    write_text(folder / "imu.csv", "# time,ax,ay,az,rx,ry,rz,qx,qy,qz,qw\n" + imu + "\n")
    if labels is not None:
        if len(labels) != n or any(len(row) != 6 for row in labels):
            raise ValueError(f"write_trace: labels must be {n} rows of 6 fields")
        # No header: VISTA parses every line's first field as a float.
        text = "\n".join(f"{t:.6f}," + ",".join(row) for t, row in zip(times, labels, strict=True))
        write_text(folder / "video_labels.csv", text + "\n")


def _share(folder: Path) -> None:
    """Give the folder and its files the usual permissions (temporary files are created private)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(folder, 0o777 & ~umask)
    for f in folder.iterdir():
        os.chmod(f, 0o666 & ~umask)


def _replace_dir(tmp: Path, out: Path) -> None:
    """Move the finished folder into place, swapping out an old one only after the new one is complete."""
    if out.exists():
        old = out.with_name(f".{out.name}.{os.getpid()}.old{TMP_SUFFIX}")
        os.replace(out, old)
        os.replace(tmp, out)
        with contextlib.suppress(OSError):
            shutil.rmtree(old)
    else:
        os.replace(tmp, out)
