"""avlib's VISTA-style simulator checked against the real VISTA 2.0.6: view fidelity, dynamics and speed.

- :func:`compare`: for a grid of lateral and yaw offsets, the CNN region of interest that avlib synthesizes in
  each convention (``exact``, ``vista``) vs the one VISTA's renderer gives from the *same* decoded frame (PSNR,
  SSIM), plus the per-pixel model of VISTA's conventions (:mod:`avlib.envs.vista_real.views`), and, when the
  trace carries its 3-D world (``avlib_world.json``), each against the true view; then the same action
  sequence driven in both simulators from the same frame (pose difference over time). Writes a table, the
  drive series, a JSON summary and a figure of image rows into ``out_dir``. Column names are
  ``<metric>_<what>_<against>`` with ``exact``/``vista`` = avlib's conventions, ``model`` = the per-pixel
  model, ``real`` = the real VISTA 2.0.6 renderer and ``truth`` = the true view.
- :func:`speed`: steps per second of VISTA's and avlib's environments (both conventions; the paper's task,
  400x640, ego + obstacle car) on the same trace, in one process.

Needs the optional ``vista`` extra (``make vista``).
"""

from __future__ import annotations

import contextlib
import csv
import io
import math
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from avlib.envs.vista.dynamics import CarGeometry, compose, relative_state
from avlib.envs.vista.env import VistaLaneEnv, VistaLaneObstacleEnv
from avlib.envs.vista.regions import cnn_region
from avlib.envs.vista.routes import SIM_SIZE, StartSampler
from avlib.envs.vista.synthesis import CameraModel, synthesize
from avlib.envs.vista.trace import Trace
from avlib.envs.vista.world import RoadWorld
from avlib.envs.vista_real.compat import import_vista
from avlib.envs.vista_real.env import VistaRealLaneObstacleEnv
from avlib.envs.vista_real.metrics import psnr, ssim
from avlib.envs.vista_real.task import load_route_paths, vista_pointer
from avlib.envs.vista_real.views import VistaViews, vista_homography_view
from avlib.io import atomic_open, write_json, write_text

DEFAULT_LATERAL = (-1.5, -0.75, 0.0, 0.75, 1.5)
"""Lateral offsets of the fidelity grid, metres (positive = right)."""
DEFAULT_YAW_DEG = (-10.0, -5.0, 0.0, 5.0, 10.0)
"""Yaw offsets of the fidelity grid, degrees (positive = left)."""
FIGURE_OFFSETS = ((0.0, 0.0), (1.5, 0.0), (-1.5, 0.0), (0.0, 10.0), (1.5, -10.0))
"""(lateral m, yaw deg) pairs shown in the figure when on the grid."""
CONVENTIONS = ("exact", "vista")
"""avlib's synthesis conventions compared."""
COMPARED = {"exact vs real VISTA": "psnr_exact_real", "vista vs real VISTA": "psnr_vista_real",
            "per-pixel model vs real VISTA": "psnr_model_real", "exact vs truth": "psnr_exact_truth",
            "vista vs truth": "psnr_vista_truth", "real VISTA vs truth": "psnr_real_truth"}
"""Headline PSNR comparisons: label -> column (min / mean / max in the summary)."""


def _source(trace: Any, frame: int, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """(native-size frame, frame at ``size``) in RGB; VISTA is fed the latter, avlib samples the former."""
    import cv2

    native = np.ascontiguousarray(trace.frames()[frame])
    if native.shape[:2] == tuple(size):
        return native, native
    return native, cv2.resize(native, (size[1], size[0]), interpolation=cv2.INTER_AREA)


def _truth_renderer(trace_dir: Path, camera: Any, frame: int) -> Any:
    """``f(relative) -> full RGB view`` from the trace's 3-D world, or None when the trace has none."""
    if not (trace_dir / "avlib_world.json").is_file():
        return None

    world = RoadWorld.load(trace_dir)
    ref = tuple(float(v) for v in world.human_poses[frame])
    return lambda rel: world.render_view(np.array(compose(ref, *rel)), camera, (camera.height, camera.width))


def _grid_row(frame: int, lat: float, yd: float, views: dict[str, np.ndarray], truth: np.ndarray | None) -> dict:
    """Metrics of one offset: each of avlib's conventions and the per-pixel model against the real VISTA, and
    everything against the true view when there is one."""

    real = views["real"]
    row = {"frame": frame, "lateral_m": lat, "yaw_deg": yd}
    for name in (*CONVENTIONS, "model"):
        row[f"psnr_{name}_real"], row[f"ssim_{name}_real"] = psnr(views[name], real), ssim(views[name], real)
    for name in (*CONVENTIONS, "real"):
        row[f"psnr_{name}_truth"] = psnr(views[name], truth) if truth is not None else math.nan
    row.update({f"black_{name}": float((views[name].max(2) == 0).mean()) for name in (*CONVENTIONS, "real")})
    return row


def fidelity_grid(trace_dir: str | Path, lateral: tuple[float, ...] = DEFAULT_LATERAL,
                  yaw_deg: tuple[float, ...] = DEFAULT_YAW_DEG, frame: int | None = None) -> tuple[list[dict], dict]:
    """Rows of per-offset image metrics and the image sets for the figure.

    Args:
        trace_dir: a VISTA-format trace folder.
        lateral, yaw_deg: the offset grid.
        frame: the recorded frame to synthesize from (default: the middle good frame of the first segment).

    Returns:
        (rows, ``{(lateral, yaw): {"exact", "vista", "model", "real", "truth"} -> ROI image or None}``).
    """

    trace_dir = Path(trace_dir)
    trace = Trace.load(trace_dir)
    frame = int(trace.segments[0][len(trace.segments[0]) // 2]) if frame is None else int(frame)
    cam = trace.camera.resized(*SIM_SIZE)
    native, src = _source(trace, frame, SIM_SIZE)
    models, region = {c: CameraModel(cam, trace.camera, convention=c) for c in CONVENTIONS}, cnn_region(cam)
    y0, x0 = int(round(region.y0)), int(round(region.x0))
    rows, cols = slice(y0, y0 + region.height), slice(x0, x0 + region.width)
    truth_of = _truth_renderer(trace_dir, cam, frame)
    vista = VistaViews(str(trace_dir / "params.xml"), SIM_SIZE)
    table, images = [], {}
    try:
        for lat in lateral:
            for yd in yaw_deg:
                rel = (float(lat), 0.0, math.radians(yd))
                views = {c: synthesize(m, native, rel, region) for c, m in models.items()}
                views["real"] = vista.render(src, rel)[rows, cols]
                views["model"] = vista_homography_view(cam, src, rel, rows, cols)
                truth = truth_of(rel)[rows, cols].copy() if truth_of else None  # the renderer reuses its buffer
                table.append(_grid_row(frame, lat, yd, views, truth))
                if (lat, yd) in FIGURE_OFFSETS:
                    images[(lat, yd)] = {**views, "truth": truth}
    finally:
        vista.close()
    return table, images


def _actions(recorded: np.ndarray, seed: int, dt: float) -> np.ndarray:
    """The recorded curvature (1/m) plus a smooth seeded weave, so the car leaves the recorded path but stays
    in the lane and under the rotation limit; fixed in advance, so both simulators get the same sequence."""
    rng = np.random.default_rng(seed)
    t = np.arange(recorded.size) * dt
    period, phase = rng.uniform(3.0, 5.0), rng.uniform(0.0, 2.0 * np.pi)
    return recorded + 0.002 * np.sin(2.0 * np.pi * t / period + phase) + rng.normal(0.0, 0.0003, recorded.size)


@contextlib.contextmanager
def _vista_wheel_base(value: float | None) -> Iterator[None]:
    """Temporarily give VISTA's ``StateDynamics`` another default wheel base (None: leave VISTA as shipped).

    VISTA's cars steer with ``tire angle = arctan(2.78 * kappa)`` but integrate the bicycle with the
    ``StateDynamics`` default of 2.8 m (every ``copy()`` drops the car's value), so it turns 0.7 % less than
    the curvature asked for. Setting the default to the car's 2.78 m isolates that from everything else.
    """
    if value is None:
        yield
        return
    from vista.entities.agents.Dynamics import StateDynamics

    saved = StateDynamics.__init__.__defaults__
    StateDynamics.__init__.__defaults__ = (*saved[:-1], float(value))
    try:
        yield
    finally:
        StateDynamics.__init__.__defaults__ = saved


def drive(trace_dir: str | Path, seconds: float = 10.0, seed: int = 0,
          vista_wheel_base: float | None = None) -> tuple[list[dict], dict]:
    """The same curvature sequence in avlib's env and in VISTA's ``Car``, from the same recorded frame.

    Both poses are expressed in the frame of the start pose (lateral right, forward, yaw left); VISTA's car
    keeps its pose that way, avlib's is rebuilt from the public ``info`` (closest frame + relative state).
    ``vista_wheel_base`` overrides VISTA's dynamics wheel base (see :func:`_vista_wheel_base`).

    Returns:
        (per-step rows, summary with the largest position and yaw differences).
    """

    vista = import_vista()
    car = CarGeometry()
    trace_dir = Path(trace_dir)
    route = load_route_paths(trace_dir)
    n = int(round(seconds / car.dt))
    ahead = float(np.median(np.concatenate([p.speeds for p in route.paths]))) * seconds + 2.0 * car.length
    starts = StartSampler([route], ahead) or StartSampler([route], 2.0 * car.length)
    if not starts:
        raise ValueError(f"{trace_dir}: no good segment is long enough for a {seconds:g} s drive")
    seg, ok, _ = starts.options[0][0]  # the first frame with enough road ahead
    start, path = int(ok[0]), route.paths[seg]
    ours = VistaLaneEnv(trace_paths=[trace_dir])
    ours.reset(seed=seed, options={"trace_index": 0, "segment_index": seg, "start_index": start})
    start_pose, rows, end = path.pose(start), [], "time"
    recorded = path.curvatures[np.minimum(start + np.arange(n), len(path) - 1)]
    with _vista_wheel_base(vista_wheel_base):  # around the car's creation too: it makes its dynamics objects
        world = vista.World([str(trace_dir)], {"road_width": ours.config.road_width})
        theirs = world.spawn_agent({"length": car.length, "width": car.width, "wheel_base": car.wheel_base,
                                    "steering_ratio": car.steering_ratio, "lookahead_road": False})
        theirs.reset(0, *vista_pointer(world.traces[0], int(path.frames[start])))
        for i, kappa in enumerate(_actions(recorded, seed, car.dt)):
            _, _, term, trunc, info = ours.step(np.array([kappa], np.float32))
            theirs.step_dynamics(np.array([kappa, theirs.human_speed]), dt=car.dt)
            rows.append(_drive_row(i, car.dt, kappa, path, start_pose, info, theirs))
            if term or trunc or theirs.done:
                end = info["terminal"] or ("vista_route_end" if theirs.done else "truncated")
                break
    ours.close()
    err = np.array([r["position_error_m"] for r in rows])
    return rows, {"steps": len(rows), "seconds": len(rows) * car.dt, "start_frame": int(path.frames[start]), "end": end,
                  "vista_wheel_base": vista_wheel_base or "as shipped (2.8 in StateDynamics)",
                  "max_position_error_m": float(err.max()), "final_position_error_m": float(err[-1]),
                  "max_yaw_error_rad": float(max(r["yaw_error_rad"] for r in rows)),
                  "max_lateral_to_path_error_m": float(max(r["lateral_to_path_error_m"] for r in rows)),
                  "same_frame_fraction": float(np.mean([r["avlib_frame"] == r["vista_frame"] for r in rows]))}


def _drive_row(i: int, dt: float, kappa: float, path: Any, start_pose: tuple, info: dict, theirs: Any) -> dict:
    idx = int(np.clip(np.searchsorted(path.frames, info["frame"]), 0, len(path) - 1))
    a = relative_state(compose(path.pose(idx), info["lateral_m"], info["longitudinal_m"], info["yaw_rad"]), start_pose)
    b = [float(v) for v in theirs.ego_dynamics.numpy()[:3]]
    return {"step": i + 1, "t_s": (i + 1) * dt, "curvature": float(kappa),
            "avlib_lateral_m": a[0], "avlib_forward_m": a[1], "avlib_yaw_rad": a[2],
            "vista_lateral_m": b[0], "vista_forward_m": b[1], "vista_yaw_rad": b[2],
            "position_error_m": math.hypot(a[0] - b[0], a[1] - b[1]), "yaw_error_rad": abs(a[2] - b[2]),
            "lateral_to_path_error_m": abs(info["lateral_m"] - float(theirs.relative_state.x)),
            "avlib_frame": int(info["frame"]), "vista_frame": int(theirs.frame_number)}


def _csv_text(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def _figure(images: dict, path: Path) -> None:
    """Rows of (avlib exact, avlib vista, VISTA, true view if known, |vista - VISTA|) ROIs, one row per offset."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [k for k in FIGURE_OFFSETS if k in images]
    has_truth = any(images[k]["truth"] is not None for k in keys)
    cols = ["avlib exact", "avlib vista", "VISTA 2.0.6"] + (["true view"] if has_truth else []) + ["|vista - VISTA| x4"]
    fig, axes = plt.subplots(len(keys), len(cols), figsize=(3.2 * len(cols), 0.95 * len(keys) + 0.6), squeeze=False)
    for r, key in enumerate(keys):
        views = images[key]
        diff = np.clip(np.abs(views["vista"].astype(np.int16) - views["real"].astype(np.int16)) * 4, 0, 255)
        truth = views["truth"] if views["truth"] is not None else np.zeros_like(views["real"])
        panels = [views["exact"], views["vista"], views["real"]] + ([truth] if has_truth else []) + [diff.astype(np.uint8)]
        for c, img in enumerate(panels):
            ax = axes[r][c]
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(cols[c], fontsize=9)
            if c == 0:
                ax.set_ylabel(f"{key[0]:+.2f} m\n{key[1]:+.0f} deg", fontsize=8)
    fig.tight_layout()
    with atomic_open(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
    plt.close(fig)


def _agg(table: list[dict], key: str) -> dict:
    vals = np.array([r[key] for r in table], dtype=np.float64)
    vals = vals[np.isfinite(vals)]
    if not vals.size:
        return {}
    return {"min": float(vals.min()), "mean": float(vals.mean()), "max": float(vals.max())}


def compare(trace_dir: str | Path, out_dir: str | Path, lateral: tuple[float, ...] = DEFAULT_LATERAL,
            yaw_deg: tuple[float, ...] = DEFAULT_YAW_DEG, frame: int | None = None, drive_seconds: float = 10.0,
            seed: int = 0) -> tuple[dict, list[Path]]:
    """Run the fidelity grid and the drive; write ``fidelity_<trace>_vista.csv``, ``vista_drive_<trace>.csv``,
    ``vista_fidelity_<trace>.png`` and ``vista_compare_<trace>.json`` into ``out_dir``.

    Returns:
        (the JSON summary, the files written).
    """

    out, name = Path(out_dir), Path(trace_dir).name
    table, images = fidelity_grid(trace_dir, lateral, yaw_deg, frame)
    series, drive_summary = drive(trace_dir, drive_seconds, seed)
    _, drive_fixed = drive(trace_dir, drive_seconds, seed, vista_wheel_base=2.78)
    summary = {"trace": str(trace_dir), "frame": table[0]["frame"], "size": [400, 640], "offsets": len(table),
               "lateral_m": list(lateral), "yaw_deg": list(yaw_deg)}
    for key in [k for k in table[0] if k.startswith(("psnr_", "ssim_"))]:
        if _agg(table, key):
            summary[key] = _agg(table, key)
    summary["drive"] = drive_summary
    summary["drive_vista_wheel_base_2.78"] = drive_fixed
    files = [out / f"fidelity_{name}_vista.csv", out / f"vista_drive_{name}.csv", out / f"vista_fidelity_{name}.png",
             out / f"vista_compare_{name}.json"]
    write_text(files[0], _csv_text(table))
    write_text(files[1], _csv_text(series))
    _figure(images, files[2])
    write_json(files[3], summary)
    return summary, files


def _time_env(env: Any, actions: np.ndarray, seed: int) -> dict:
    clock = time.perf_counter
    t0 = clock()
    env.reset(seed=seed)
    reset_s, resets, stepping = clock() - t0, 0, 0.0
    for a in actions:
        t0 = clock()
        _, _, term, trunc, _ = env.step(np.array([a], np.float32))
        stepping += clock() - t0
        if term or trunc:
            env.reset()
            resets += 1
    n = len(actions)
    split = {k: 1000.0 * v / n for k, v in env.step_timings.items()}
    return {"steps": n, "steps_per_s": n / stepping, "ms_per_step": 1000.0 * stepping / n, "first_reset_s": reset_s,
            "resets": resets, "split_ms": split}


def speed(trace_dir: str | Path, steps: int = 30, seed: int = 0, avlib_steps: int | None = None) -> dict:
    """Steps/s of avlib's ``VistaLaneObstacleEnv`` (``avlib``: exact convention, ``avlib_vista``: vista) and of
    ``VistaRealLaneObstacleEnv`` (real VISTA) on one trace.

    Both run the paper's task (CNN observation from a 400x640 camera, ego + obstacle car) with the same seeded
    gentle actions; only ``step()`` is timed. avlib's env runs ``avlib_steps`` (default ``max(50 * steps,
    500)``) steps so its timing is not dominated by clock resolution.
    """

    avlib_steps = avlib_steps or max(50 * steps, 500)
    rng = np.random.default_rng(seed)
    k = 0.3354
    actions = 0.1 * k * rng.uniform(-1.0, 1.0, max(steps, avlib_steps))
    t0 = time.perf_counter()
    real = VistaRealLaneObstacleEnv(trace_paths=[trace_dir])
    build_s = time.perf_counter() - t0
    try:
        vista = _time_env(real, actions[:steps], seed)
    finally:
        real.close()
    vista["build_s"] = build_s
    timed = {}
    for key, convention in (("avlib", "exact"), ("avlib_vista", "vista")):
        ours = VistaLaneObstacleEnv(trace_paths=[trace_dir], synthesis=convention)
        timed[key] = _time_env(ours, actions[:avlib_steps], seed)
        ours.close()
    return {"trace": str(trace_dir), "size": [400, 640], "cars": 2, "obs": "cnn", "cpu_count": os.cpu_count(),
            "vista": vista, **timed, "speedup": timed["avlib"]["steps_per_s"] / vista["steps_per_s"]}
