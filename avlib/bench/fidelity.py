"""``avlib bench fidelity TRACE``: how far from the recorded path synthesized views stay faithful.

Real data has no ground truth for a novel view; a trace recorded by ``avlib traces synth`` does, because
its 3-D world is stored beside it. For sample frames we move the ego sideways (0 to 1.5 m) and turn it
(0 to 10 degrees) away from the recorded pose, synthesize the view from the recorded frame exactly as the
environments do (FIXED_PLANE, observation ROI and full frame) and compare it with the true view rendered
from the world at that pose. The drop in PSNR is the error model of data-driven simulation: parallax of
everything off the ground plane, disoccluded (black) borders, and the recording's own compression. A second
ROI score after a small Gaussian blur separates those from the renderer's texture aliasing, which differs
between any two viewpoints even where the synthesized geometry is exact.

Both synthesis conventions are measured: ``exact`` (the calibration's pinhole geometry; the unsuffixed
columns) and ``vista`` (what VISTA 2.0.6 computes; the ``_vista`` columns). ``--against vista`` compares both
with the real VISTA's renderer instead (:mod:`avlib.bench.vista_compare`).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from avlib import paths
from avlib.bench.vista_compare import COMPARED, compare, speed
from avlib.envs.vista.dynamics import compose
from avlib.envs.vista.regions import cnn_region, full_region
from avlib.envs.vista.routes import SIM_SIZE
from avlib.envs.vista.synthesis import CameraModel, synthesize
from avlib.envs.vista.trace import Trace
from avlib.envs.vista.world import RoadWorld
from avlib.envs.vista_real.metrics import psnr
from avlib.io import atomic_open

METRICS = ["psnr_roi_db", "psnr_roi_lowpass_db", "psnr_full_db", "black_roi_pct"]
"""Per-offset metrics, for the ``exact`` convention; the ``vista`` convention's carry a ``_vista`` suffix."""
CONVENTIONS = {"exact": "", "vista": "_vista"}
"""Synthesis convention -> column suffix."""
COLUMNS = ["sweep", "lateral_m", "yaw_deg", *METRICS, *(f"{m}{CONVENTIONS['vista']}" for m in METRICS), "frames"]
LOWPASS_SIGMA_PX = 2.0
"""Gaussian blur before ``psnr_roi_lowpass_db``: removes texture-sampling noise of the renderer, keeps geometry."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``avlib bench fidelity``."""
    parser.add_argument("trace", type=Path, help="a trace folder recorded by `avlib traces synth` (with avlib_world.json)")
    parser.add_argument("--out", type=Path, default=paths.BENCH, help="folder for fidelity_<trace>.csv (default: bench/)")
    parser.add_argument("--frames", type=int, default=4, help="sample frames spread over the trace (default: 4)")
    parser.add_argument("--lateral-steps", type=int, default=6, help="lateral offsets from 0 to 1.5 m (default: 6 steps)")
    parser.add_argument("--yaw-steps", type=int, default=5, help="yaw offsets from 0 to 10 degrees (default: 5 steps)")
    parser.add_argument("--against", choices=("truth", "vista"), default="truth",
                        help="compare both synthesis conventions (exact, vista) with the true rendered view (default) "
                             "or with the real VISTA 2.0.6 (make vista; writes fidelity_<trace>_vista.csv and "
                             "vista_*_<trace>.*)")


def offsets(lateral_steps: int, yaw_steps: int) -> list[tuple[str, float, float]]:
    """(sweep, lateral m, yaw degrees): a lateral sweep at yaw 0 and a yaw sweep at lateral 0."""
    rows = [("lateral", 1.5 * i / lateral_steps, 0.0) for i in range(lateral_steps + 1)]
    return rows + [("yaw", 0.0, 10.0 * i / yaw_steps) for i in range(1, yaw_steps + 1)]


def _scores(model, frame, true, rel: tuple, roi, full, true_roi) -> tuple[float, float, float, float]:
    """(ROI PSNR, low-passed ROI PSNR, full-frame PSNR, black ROI fraction) of one synthesized view."""
    import cv2

    synth_roi = synthesize(model, frame, rel, roi)
    blur = [cv2.GaussianBlur(x, (0, 0), LOWPASS_SIGMA_PX) for x in (synth_roi, true_roi)]
    full_score = psnr(synthesize(model, frame, rel, full), true)
    return psnr(synth_roi, true_roi), psnr(*blur), full_score, float((synth_roi.max(2) == 0).mean())


def measure(trace_dir: Path, n_frames: int, sweep: list[tuple[str, float, float]]) -> list[dict]:
    """Mean PSNR of synthesized (both conventions) against true views per offset, over ``n_frames`` frames."""
    import numpy as np

    trace, world = Trace.load(trace_dir), RoadWorld.load(trace_dir)
    frames = trace.frames()
    camera = trace.camera.resized(*SIM_SIZE)
    models = {c: CameraModel(camera, trace.camera, convention=c) for c in CONVENTIONS}
    identity = CameraModel(camera)
    roi, full = cnn_region(camera), full_region(camera)
    # Sample frames spread over the good frames, away from both ends.
    good = np.flatnonzero(trace.good_frames)
    picks = good[np.linspace(0, good.size - 1, n_frames + 2).round().astype(int)[1:-1]]
    rows = []
    for name, lateral, yaw_deg in sweep:
        rel = (lateral, 0.0, math.radians(yaw_deg))
        scores = {c: [] for c in CONVENTIONS}
        for i in picks.tolist():
            true = world.render_view(np.array(compose(tuple(world.human_poses[i]), *rel)), camera, size=SIM_SIZE)
            true_roi = synthesize(identity, true, (0.0, 0.0, 0.0), roi)  # the same window of the true frame
            for c, model in models.items():
                scores[c].append(_scores(model, np.asarray(frames[i]), true, rel, roi, full, true_roi))
        row = {"sweep": name, "lateral_m": round(lateral, 3), "yaw_deg": round(yaw_deg, 2), "frames": len(picks)}
        for c, suffix in CONVENTIONS.items():
            mean = np.array(scores[c]).mean(0)
            row.update({f"{m}{suffix}": round(float(v) * (100.0 if m == "black_roi_pct" else 1.0), 2)
                        for m, v in zip(METRICS, mean, strict=True)})
        rows.append(row)
    return rows


def summary_lines(table, columns: dict[str, str]) -> list[str]:
    """``label: min / mean / max dB`` of each ``{label: column}`` over the table's offsets (finite values)."""
    import numpy as np

    out = []
    for label, column in columns.items():
        v = np.asarray(table[column], dtype=np.float64)
        v = v[np.isfinite(v)]
        if v.size:
            out.append(f"{label}: min {v.min():.1f} / mean {v.mean():.1f} / max {v.max():.1f} dB")
    return out


def run(args: argparse.Namespace) -> int:
    """Measure, print the table and write ``<out>/fidelity_<trace>.csv``; 2 on a trace without a world."""
    import pandas as pd

    if args.against == "vista":
        return _against_vista(args)
    if args.frames < 1 or args.lateral_steps < 1 or args.yaw_steps < 1:
        print("avlib bench fidelity: --frames, --lateral-steps and --yaw-steps must be >= 1")
        return 2
    try:
        rows = measure(args.trace, args.frames, offsets(args.lateral_steps, args.yaw_steps))
    except (FileNotFoundError, ValueError) as exc:
        print(f"avlib bench fidelity: {exc}")
        return 2
    table = pd.DataFrame(rows, columns=COLUMNS)
    print(f"FIXED_PLANE fidelity on {args.trace} (synthesized vs true view; ROI = the 70x310 observation; "
          "unsuffixed columns: exact convention, _vista: vista convention)")
    print(table.to_string(index=False))
    print("\n".join(summary_lines(table, {f"ROI PSNR vs truth, {c}": f"psnr_roi_db{x}" for c, x in CONVENTIONS.items()})))
    out = Path(args.out) / f"fidelity_{Path(args.trace).name}.csv"
    with atomic_open(out, "w") as fh:
        table.to_csv(fh, index=False)
    print(f"wrote {out}")
    return 0


def _against_vista(args: argparse.Namespace) -> int:
    """Both conventions and the dynamics against the real VISTA on the same trace (tables and figure into --out)."""
    import json

    try:
        summary, files = compare(args.trace, args.out)
    except ImportError as exc:
        print(f"avlib bench fidelity --against vista: the real VISTA is not installed ({exc}); run `make vista`")
        return 2
    summary["speed"] = speed(args.trace, steps=30)
    print(json.dumps(summary, indent=2, default=str))
    for label, key in COMPARED.items():
        if key in summary:
            s = summary[key]
            print(f"{label}: min {s['min']:.1f} / mean {s['mean']:.1f} / max {s['max']:.1f} dB")
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0
