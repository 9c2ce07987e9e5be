"""Record synthetic drives into VISTA-format traces, and the trace-prep stage that records the paper's four.

No real trace can be downloaded here, so the trace-prep stage drives a "human" car through a PyBullet
3-D road world and records its front camera at 30 fps with a calibration like VISTA's rig. The
simulator then uses these frames exactly as it would use real ones; the world itself is kept beside the
trace (``avlib_world.json``) only as ground truth for fidelity measurements.

Example:
    >>> record_trace("data/traces/road1_dusk_glare", road=1, reverse=False, lighting="dusk_glare", seconds=60)
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from avlib import paths
from avlib.envs.vista import lighting as lighting_mod
from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.contact import contact_sheet
from avlib.envs.vista.driver import Drive, drive_lane
from avlib.envs.vista.roads import LANE_WIDTH, ROAD_LENGTH, ROADS, place_objects, road_centerline
from avlib.envs.vista.trace import Trace, TraceError, write_trace
from avlib.envs.vista.world import WORLD_FILE, RoadWorld
from avlib.folders import is_hidden

START_S = 40.0
"""m along the lane where every drive starts (road behind it keeps re-localization well defined)."""
VIEW_AHEAD_M = 250.0
"""m of road kept beyond the end of the drive, so the last frames still see road to the horizon haze."""


_RECORDER_MODULES = ("camera", "driver", "ground", "lighting", "meshes", "recorder", "roads", "scene", "tracefiles",
                     "world")


RECIPE_FILE = "recipe.json"
"""What a trace was recorded from (:func:`recipe`): the recorder code's digest and the recording's settings, beside
the trace's files. It decides whether :func:`prepare_traces` may keep a recording, and it is what the training
stages depend on instead of the frames. The frames are bit-identical on one kind of CPU, but not between
instruction sets: recorded on an AVX2 and on an AVX-512 CPU, 50 of ``road1_dusk_glare``'s 1,800 frames differ, in
7e-6 of their values (holding numpy and OpenCV to AVX2 did not remove it; its source is not pinned down). A fresh
clone on another machine thus records its own frames and still finds the committed runs up to date; a new
recorder or new settings change the recipe and retrain them."""


def code_version() -> str:
    """Digest of the recorder's source: a trace recorded by other code is not reused by :func:`prepare_traces`."""
    import hashlib

    here = Path(__file__).parent
    digest = hashlib.sha1()
    for name in _RECORDER_MODULES:
        digest.update((here / f"{name}.py").read_bytes())
    return digest.hexdigest()[:12]


def recipe(settings: dict) -> dict:
    """The content of :data:`RECIPE_FILE` for a recording's settings (``RoadWorld.recording``)."""
    return {"recorder": code_version(), **settings}


def _recipe_text(settings: dict) -> str:
    return json.dumps(recipe(settings), sort_keys=True, indent=1) + "\n"


def _road_name(road: int | str) -> str:
    name = str(road)
    if name not in ROADS:
        raise ValueError(f"road {road!r} is not one of {', '.join(ROADS)}")
    return name


def build_world(road: int | str, reverse: bool, lighting: str, seconds: float, seed: int,
                fps: float) -> tuple[RoadWorld, Drive]:
    """The world and the human drive of one recording (no rendering yet)."""
    road = _road_name(road)
    light = lighting_mod.preset(lighting)
    if not (seconds > 0 and math.isfinite(seconds)):
        raise ValueError(f"seconds={seconds!r} must be a positive number")
    if not 1.0 <= fps <= 240.0:
        raise ValueError(f"fps={fps!r} is out of range [1, 240]")
    n = max(2, int(round(seconds * fps)))
    road_line = road_centerline(road, max(ROAD_LENGTH, START_S + 12.5 * n / fps + VIEW_AHEAD_M))
    travel = road_line.reversed() if reverse else road_line
    drive = drive_lane(travel.offset(-LANE_WIDTH / 2), n, fps, np.random.default_rng(seed), START_S)
    # The low sun of a preset sits at its azimuth relative to the drive's mean heading (dusk_glare: dead ahead).
    mean_heading = math.atan2(np.sin(drive.poses[:, 2]).mean(), np.cos(drive.poses[:, 2]).mean())
    settings = {"road": road, "reverse": bool(reverse), "lighting": lighting, "seconds": float(seconds),
                "seed": int(seed), "fps": float(fps)}
    return RoadWorld(road, reverse, road_line.points, place_objects(road_line, road), light,
                     mean_heading + math.radians(light.sun_azimuth_rel), drive.poses, drive.times,
                     recording=settings), drive


def record_trace(out_dir: str | Path, road: int | str, reverse: bool = False, lighting: str = "noon",
                 seconds: float = 60.0, size: tuple[int, int] = (400, 640), seed: int = 0, fps: float = 30.0,
                 progress: bool = False) -> Path:
    """Record one drive into the VISTA-format trace folder ``out_dir`` (replaced atomically if present).

    Args:
        out_dir: trace folder to write.
        road: 1 or 2 (the two roads), or "straight" (for geometry tests).
        reverse: drive the road in the other direction (in the other lane).
        lighting: a preset of :data:`avlib.envs.vista.lighting.PRESETS`.
        seconds: length of the drive.
        size: (h, w) of the frames; the RIG calibration is scaled to it.
        seed: seed of the driver's wander; the same arguments give the identical trace.
        fps: frame rate.
        progress: show a tqdm progress bar.
    """
    out = Path(out_dir)
    h, w = (int(v) for v in size)
    if min(h, w) < 16:
        raise ValueError(f"size {size!r} is too small (each side >= 16)")
    world, drive = build_world(road, reverse, lighting, seconds, seed, fps)
    world.recording["size"] = [h, w]
    camera = CameraParams.rig(h, w)
    labels = [("day", "dry", "local", "stable", "reverse" if reverse else "forward", f"road{world.road}-{lighting}")]
    frames = _render(world, camera, out.name, progress)
    try:
        write_trace(out, frames, drive.times, drive.speeds, drive.yaw_rates, camera, labels=labels * len(drive.times),
                    extra_files={WORLD_FILE: json.dumps(world.to_dict()) + "\n", RECIPE_FILE: _recipe_text(world.recording)})
    finally:
        world.close()
    return out


def _render(world: RoadWorld, camera: CameraParams, name: str, progress: bool) -> Iterator[np.ndarray]:
    poses = world.human_poses
    if progress:
        from tqdm import tqdm

        poses = tqdm(poses, desc=f"recording {name}", unit="frame", leave=False)
    for pose in poses:
        yield world.render_view(pose, camera)


def prepare_traces(params, out_dir: str | Path, progress: bool = True, workers: int | None = None,
                   raw_dir: str | Path | None = None) -> list[Path]:
    """The trace-prep stage: record every drive of ``params.traces`` and check the real traces in ``raw_dir``.

    A recording whose folder already holds a valid trace made with the same settings is kept (a killed
    stage resumes where it stopped). Recordings run in parallel processes, one per CPU core. Writes
    ``out_dir/contact_sheet.png``.

    Args:
        params: an :class:`avlib.config.Params`.
        out_dir: where the trace folders go (``data/traces``).
        progress: show progress bars.
        workers: processes to record with (default: one per core, at most one per recording).
        raw_dir: folder of real traces to validate (default: ``out_dir/raw`` if it exists, else ``data/traces/raw``).

    Returns:
        The trace folders, recorded ones first, then valid real ones.
    """
    out = Path(out_dir)
    size = tuple(int(v) for v in params.traces.size)
    seconds = float(params.budget.trace_seconds)
    jobs, folders = [], []
    for rec in params.traces.recordings:
        folder = out / rec.name
        folders.append(folder)
        job = (str(folder), str(rec.road), bool(rec.reverse), rec.lighting, seconds, size, int(rec.seed))
        wanted = {"road": job[1], "reverse": job[2], "lighting": job[3], "seconds": seconds, "seed": job[6],
                  "fps": 30.0, "size": list(size)}
        if not _up_to_date(folder, wanted):
            jobs.append(job)
    _run_jobs(jobs, progress, workers)
    if raw_dir is None:
        raw_dir = out / "raw" if (out / "raw").is_dir() else paths.RAW_TRACES
    raw = Path(raw_dir)
    real = [Trace.load(d).path for d in sorted(raw.iterdir()) if d.is_dir() and not is_hidden(d)] if raw.is_dir() else []

    contact_sheet(folders + real, out / "contact_sheet.png")
    return folders + real


def _record_job(job: tuple, progress: bool = False) -> str:
    folder, road, reverse, lighting, seconds, size, seed = job
    return str(record_trace(folder, road, reverse, lighting, seconds, size, seed, progress=progress))


def _run_jobs(jobs: list[tuple], progress: bool, workers: int | None) -> None:
    import os

    workers = min(len(jobs), workers or os.cpu_count() or 1)
    if workers <= 1:
        for job in jobs:
            _record_job(job, progress)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm import tqdm

    # spawn, not fork: each worker builds its own PyBullet client in a clean interpreter.
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_record_job, job) for job in jobs]
        for future in tqdm(as_completed(futures), total=len(futures), desc="recording traces", unit="trace",
                           disable=not progress):
            future.result()


def _up_to_date(folder: Path, wanted: dict) -> bool:
    try:
        world = RoadWorld.load(folder)
        Trace.load(folder)
    except (FileNotFoundError, ValueError, TraceError):
        return False
    try:
        recorded_from = (folder / RECIPE_FILE).read_text()
    except (OSError, UnicodeDecodeError):
        return False
    return world.recording == wanted and recorded_from == _recipe_text(wanted)
