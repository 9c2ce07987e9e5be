"""The recorded routes an environment drives on: traces found, loaded, and episode starts sampled.

A route is one good segment of one trace, with the human car's path rebuilt from the trace's speed and
curvature (the data-driven simulator knows nothing else). Starts are sampled as VISTA's ``World.reset``
does: a trace with probability proportional to its frames, a segment proportional to its length, and a
frame by VISTA's default mode (a 100-bin histogram of |curvature|, ``p ~ 1 / (density + 0.001)^2``, which
favours rare, sharp curves), among the frames that leave enough road ahead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.dynamics import RecordedPath

SIM_SIZE = (400, 640)
"""(h, w) at which frames are synthesized, as in the paper (VISTA ``config['size']``)."""


class NoTracesError(FileNotFoundError):
    """No trace folder was given or found."""


def find_traces(trace_paths: list[str | Path] | None = None) -> list[Path]:
    """The trace folders to use: ``trace_paths`` if given, else every trace under ``data/traces/``.

    ``data/traces/raw/`` holds real traces a user dropped in; its sub-folders with a ``camera_front.avi`` are
    used too.

    Raises:
        NoTracesError: nothing to drive on; the message says how to make traces.
    """
    from avlib import paths

    if trace_paths is not None:
        found = [Path(p) for p in ([trace_paths] if isinstance(trace_paths, str | Path) else trace_paths)]
        if not found:
            raise NoTracesError("trace_paths is empty; give at least one trace folder")
        return found
    root = Path(paths.TRACES)
    found = []
    if root.is_dir():
        for child in sorted(p for p in root.iterdir() if p.is_dir()):
            if child.name == "raw":
                found += sorted(p for p in child.iterdir() if (p / "camera_front.avi").is_file())
            elif (child / "camera_front.avi").is_file() or (child / "params.xml").is_file():
                found.append(child)
    if not found:
        raise NoTracesError(f"no traces under {root}; record them with `dvc repro trace_prep` "
                            "(or pass trace_paths=[...] to the environment)")
    return found


@dataclass
class Route:
    """One loaded trace: its frames (native size), the camera at :data:`SIM_SIZE` and as recorded, a path per
    good segment."""

    name: str
    frames: np.ndarray
    camera: CameraParams
    source_camera: CameraParams
    paths: list[RecordedPath]
    curvatures: list[np.ndarray]


def load_route(path: Path) -> Route:
    """Load a trace folder (``TraceError`` names the broken file) and rebuild its segment paths."""
    from avlib.envs.vista.trace import Trace, TraceError

    trace = Trace.load(path)
    if not trace.segments:
        raise TraceError(f"{path}: no good frames (speed > 2.5 m/s, labels); the trace cannot be driven")
    paths, curvatures = [], []
    for seg in trace.segments:
        t = trace.frame_times[seg]
        k = np.asarray(trace.f_curvature(t), dtype=np.float64)
        paths.append(RecordedPath(t, np.asarray(trace.f_speed(t), dtype=np.float64), k, seg))
        curvatures.append(k)
    return Route(Path(path).name, trace.frames(), trace.camera.resized(*SIM_SIZE), trace.camera, paths, curvatures)


def _frame_weights(curvature: np.ndarray) -> np.ndarray:
    """VISTA's default reset mode: inverse-square density of |curvature| in a 100-bin histogram."""
    k = np.abs(curvature)
    hist, edges = np.histogram(k, bins=100, density=True)
    bins = np.clip(np.searchsorted(edges, k, side="right") - 1, 0, 99)
    w = 1.0 / (hist[bins] + 1e-3) ** 2
    return w / w.sum()


def start_candidates(routes: list[Route], ahead_m: float) -> list[tuple[int, int, np.ndarray]]:
    """(route, segment, start indices) whose remaining path is at least ``ahead_m`` metres long."""
    out = []
    for r, route in enumerate(routes):
        for s, path in enumerate(route.paths):
            ok = np.flatnonzero(path.arc[-1] - path.arc[:-1] >= ahead_m)
            if ok.size:
                out.append((r, s, ok))
    return out


def sample_start(routes: list[Route], candidates: list[tuple[int, int, np.ndarray]],
                 rng: np.random.Generator) -> tuple[int, int, int]:
    """Draw (route, segment, start index): trace by frames, segment by length, frame by VISTA's curvature mode."""
    frames_per_route = np.zeros(len(routes))
    for r, _, ok in candidates:
        frames_per_route[r] += ok.size
    r = int(rng.choice(len(routes), p=frames_per_route / frames_per_route.sum()))
    mine = [(s, ok) for rr, s, ok in candidates if rr == r]
    lengths = np.array([ok.size for _, ok in mine], dtype=np.float64)
    s, ok = mine[int(rng.choice(len(mine), p=lengths / lengths.sum()))]
    weights = _frame_weights(routes[r].curvatures[s][ok])
    return r, s, int(ok[rng.choice(ok.size, p=weights)])
