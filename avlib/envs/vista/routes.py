"""The recorded routes an environment drives on: traces found, loaded, and episode starts sampled.

A route is one good segment of one trace, with the human car's path rebuilt from the trace's speed and
curvature (the data-driven simulator knows nothing else). Starts are sampled as VISTA's ``World.reset``
does: a trace with probability proportional to its frames, a segment proportional to its length (both
counting the frames that can start an episode), and a frame by VISTA's default mode (a 100-bin histogram
of |curvature|, ``p ~ 1 / (density + 0.001)^2``, which favours rare, sharp curves), among the frames that
leave enough road ahead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avlib import paths
from avlib.envs.vista.camera import CAMERA_NAME, CameraParams
from avlib.envs.vista.dynamics import RecordedPath
from avlib.envs.vista.trace import Trace, TraceError
from avlib.folders import is_hidden

SIM_SIZE = (400, 640)
"""(h, w) at which frames are synthesized, as in the paper (VISTA ``config['size']``)."""


class NoTracesError(FileNotFoundError):
    """No trace folder was given or found."""


TRACE_CONTAINERS = ("raw", "synthetic")
"""Sub-folders of ``data/traces`` that hold traces rather than being one: real traces a user dropped in, and
the ones the ``trace_prep`` stage records."""


def find_traces(trace_paths: list[str | Path] | None = None) -> list[Path]:
    """The trace folders to use: ``trace_paths`` if given, else every trace under ``data/traces/``.

    Raises:
        NoTracesError: nothing to drive on; the message says how to make traces.
    """

    if trace_paths is not None:
        found = [Path(p) for p in ([trace_paths] if isinstance(trace_paths, str | Path) else trace_paths)]
        if not found:
            raise NoTracesError("trace_paths is empty; give at least one trace folder")
        return found
    found = trace_folders(Path(paths.TRACES))
    if not found:
        raise NoTracesError(f"no traces under {paths.TRACES}; record them with `dvc repro trace_prep` "
                            "(or pass trace_paths=[...] to the environment)")
    return found


def trace_folders(root: Path) -> list[Path]:
    """The trace folders under ``root``: its sub-folders and those of its :data:`TRACE_CONTAINERS`.

    A trace folder holds ``camera_front.avi`` or ``params.xml``; hidden and temporary folders (such as a killed
    recording's ``.<name>.*.tmp``) are skipped. Sorted by name at each level.
    """
    found: list[Path] = []
    for child in _visible_dirs(root):
        if child.name in TRACE_CONTAINERS:
            found += [p for p in _visible_dirs(child) if _holds_trace(p)]
        elif _holds_trace(child):
            found.append(child)
    return found


def _visible_dirs(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_dir() and not is_hidden(p)) if folder.is_dir() else []


def _holds_trace(folder: Path) -> bool:
    return (folder / f"{CAMERA_NAME}.avi").is_file() or (folder / "params.xml").is_file()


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


def load_route(path: Path, decode_frames: bool = True) -> Route:
    """Load a trace folder (``TraceError`` names the broken file) and rebuild its segment paths.

    With ``decode_frames=False`` the route carries no frames and keeps the camera as recorded (for a simulator
    that reads the video itself, such as the real VISTA).
    """

    trace = Trace.load(path)
    if not trace.segments:
        raise TraceError(f"{path}: no good frames (speed > 2.5 m/s, labels); the trace cannot be driven")
    paths, curvatures = [], []
    for seg in trace.segments:
        t = trace.frame_times[seg]
        k = np.asarray(trace.f_curvature(t), dtype=np.float64)
        paths.append(RecordedPath(t, np.asarray(trace.f_speed(t), dtype=np.float64), k, seg))
        curvatures.append(k)
    if not decode_frames:
        empty = np.zeros((0, trace.camera.height, trace.camera.width, 3), np.uint8)
        return Route(Path(path).name, empty, trace.camera, trace.camera, paths, curvatures)
    return Route(Path(path).name, trace.frames(), trace.camera.resized(*SIM_SIZE), trace.camera, paths, curvatures)


def _frame_weights(curvature: np.ndarray) -> np.ndarray:
    """VISTA's default reset mode: inverse-square density of |curvature| in a 100-bin histogram."""
    k = np.abs(curvature)
    hist, edges = np.histogram(k, bins=100, density=True)
    bins = np.clip(np.searchsorted(edges, k, side="right") - 1, 0, 99)
    w = 1.0 / (hist[bins] + 1e-3) ** 2
    return w / w.sum()


@dataclass
class StartSampler:
    """VISTA's reset draw over the frames that leave ``ahead_m`` metres and ``ahead_s`` seconds of recorded road.

    Each level (trace, segment, frame) is drawn by inverting a cumulative weight table with one uniform
    number, which is what ``rng.choice(p=...)`` does, without re-validating ``p`` at every reset.
    """

    routes: list[Route]
    ahead_m: float
    ahead_s: float = 0.0

    def __post_init__(self) -> None:
        self.options: dict[int, list[tuple[int, np.ndarray, np.ndarray]]] = {}
        for r, route in enumerate(self.routes):
            for s, path in enumerate(route.paths):
                ok = np.flatnonzero((path.arc[-1] - path.arc[:-1] >= self.ahead_m)
                                    & (path.times[-1] - path.times[:-1] >= self.ahead_s))
                if ok.size:
                    cdf = np.cumsum(_frame_weights(route.curvatures[s][ok]))
                    self.options.setdefault(r, []).append((s, ok, cdf))
        self._route_ids = sorted(self.options)
        self._route_cdf = np.cumsum([sum(ok.size for _, ok, _ in self.options[r]) for r in self._route_ids])
        self._segment_cdf = {r: np.cumsum([ok.size for _, ok, _ in opts]) for r, opts in self.options.items()}

    def __bool__(self) -> bool:
        return bool(self.options)

    def sample(self, rng: np.random.Generator) -> tuple[int, int, int]:
        """(route, segment, start index): trace by frames, segment by length, frame by VISTA's curvature mode."""
        r = self._route_ids[_draw(self._route_cdf, rng)]
        s, ok, cdf = self.options[r][_draw(self._segment_cdf[r], rng)]
        return r, s, int(ok[_draw(cdf, rng)])


def _draw(cdf: np.ndarray, rng: np.random.Generator) -> int:
    """Index drawn with probability proportional to the increments of ``cdf``."""
    return min(int(np.searchsorted(cdf, rng.random() * cdf[-1], side="right")), len(cdf) - 1)
