"""Contact sheet: a grid of sample frames of several traces, one row per trace, for a quick look."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from avlib.envs.vista.trace import Trace
from avlib.io import atomic_open


def contact_sheet(traces: list[Path], path: str | Path, per_trace: int = 5, tile: tuple[int, int] = (160, 256)) -> Path:
    """Write a PNG with ``per_trace`` evenly spaced frames of each trace, labelled with the trace name.

    Frames are read straight from each video (no decode cache), so this stays cheap for long traces.
    """
    import cv2

    rows = []
    for folder in traces:
        trace = Trace.load(folder)
        picks = np.linspace(0, trace.num_frames - 1, per_trace).round().astype(int)
        cap = cv2.VideoCapture(str(Path(folder) / "camera_front.avi"))
        tiles = []
        for k in picks:
            cap.set(cv2.CAP_PROP_POS_FRAMES, int(k))
            ok, bgr = cap.read()
            bgr = cv2.resize(bgr, tile[::-1], interpolation=cv2.INTER_AREA) if ok else np.zeros((*tile, 3), np.uint8)
            cv2.putText(bgr, f"t={trace.frame_times[k] - trace.frame_times[0]:.1f}s", (6, tile[0] - 8),
                        cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
            tiles.append(bgr)
        cap.release()
        row = np.hstack(tiles)
        banner = np.full((22, row.shape[1], 3), 30, np.uint8)
        cv2.putText(banner, Path(folder).name, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (240, 240, 240), 1, cv2.LINE_AA)
        rows.append(np.vstack([banner, row]))
    sheet = np.vstack(rows) if rows else np.zeros((*tile, 3), np.uint8)
    ok, png = cv2.imencode(".png", sheet)
    with atomic_open(path, "wb") as fh:
        fh.write(png.tobytes())
    return Path(path)
