"""Synthesis against the recorder's 3-D world: a short straight-road recording and ``avlib bench fidelity``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest

from avlib.envs.vista.dynamics import compose
from avlib.envs.vista.regions import cnn_region
from avlib.envs.vista.synthesis import CameraModel, synthesize

EDGE_LINE = -3.85
"""Road-centre offset of the recorder's right edge line (``world.markings()``), m."""


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two seconds of the recorder's straight road at 400x640, frame cache in a temporary folder."""
    from avlib import paths
    from avlib.envs.vista.recorder import record_trace

    root = tmp_path_factory.mktemp("fidelity")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(paths, "DATA", root / "data")
        path = record_trace(root / "straight", "straight", seconds=2.0, size=(400, 640), seed=0)
        yield path


@pytest.fixture(autouse=True)
def _cache(straight: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from avlib import paths

    monkeypatch.setattr(paths, "DATA", straight.parent / "data")


def _predicted_column(world, camera, ego: tuple[float, float, float], row: float, line_offset: float) -> float:
    """Image column of the point of a road-parallel line at ``line_offset`` seen in image ``row`` (pinhole model)."""
    _, y_cam, road_heading = (float(np.asarray(v).reshape(-1)[0]) for v in world.centerline.project(np.array(ego[:2])))
    psi, th = ego[2] - road_heading, camera.pitch
    a = (row - camera.cy) / camera.fy
    t = camera.height_m / (a * math.cos(th) + math.sin(th))  # ray length factor to the ground
    forward = t * (math.cos(th) - a * math.sin(th))
    left = (line_offset - y_cam - forward * math.sin(psi)) / math.cos(psi)
    return camera.cx - camera.fx * left / t


def _line_centre(row: np.ndarray, guess: float, half: int = 6) -> float:
    """Centre of the bright line near ``guess``: midpoint of its two half-maximum crossings (sub-pixel)."""
    lo = int(round(guess)) - half
    lum = row[lo:lo + 2 * half + 1].astype(np.float64).mean(1)
    k = int(np.argmax(lum))
    level = 0.5 * (lum[k] + min(lum[:k + 1].min(), lum[k:].min()))
    i = k
    while i > 0 and lum[i - 1] > level:
        i -= 1
    j = k
    while j < lum.size - 1 and lum[j + 1] > level:
        j += 1
    left = i - 1 + (level - lum[i - 1]) / (lum[i] - lum[i - 1]) if i > 0 else float(i)
    right = j + (lum[j] - level) / (lum[j] - lum[j + 1]) if j < lum.size - 1 else float(j)
    return lo + 0.5 * (left + right)


@pytest.mark.parametrize("lateral", [0.6, -0.8, 1.2])
def test_edge_line_lands_where_the_geometry_predicts(straight, lateral):
    """Ego moved sideways on the recorded straight road: the edge line shifts as the pinhole model says (<= 1 px).

    The detector's bias on this renderer's line is measured on the recorded frame at the recorded pose and
    removed, so the check is on where the homography moves the line.
    """
    from avlib.envs.vista.trace import Trace
    from avlib.envs.vista.world import RoadWorld

    trace, world = Trace.load(straight), RoadWorld.load(straight)
    camera, region = trace.camera, cnn_region(trace.camera)
    i = trace.num_frames // 2
    human = tuple(float(v) for v in world.human_poses[i])
    recorded = np.asarray(trace.frames()[i])
    view = synthesize(CameraModel(camera), recorded, (lateral, 0.0, 0.0), region)
    ego = compose(human, lateral, 0.0, 0.0)
    errors = []
    for r in range(20, region.height, 5):
        v = region.y0 + r
        at_human = _predicted_column(world, camera, human, v, EDGE_LINE)
        bias = _line_centre(recorded[int(v)], at_human) - at_human
        expected = _predicted_column(world, camera, ego, v, EDGE_LINE) - region.x0
        errors.append(_line_centre(view[r], expected) - expected - bias)
    assert len(errors) >= 8
    assert np.abs(errors).max() <= 1.0, np.round(errors, 2)


def test_bench_fidelity_writes_the_table(straight, tmp_path, capsys):
    from avlib.bench import fidelity

    parser = argparse.ArgumentParser()
    fidelity.add_arguments(parser)
    args = parser.parse_args([str(straight), "--out", str(tmp_path), "--frames", "1", "--lateral-steps", "2",
                              "--yaw-steps", "1"])
    assert fidelity.run(args) == 0
    import pandas as pd

    table = pd.read_csv(tmp_path / "fidelity_straight.csv")
    assert list(table.columns) == fidelity.COLUMNS and len(table) == 4
    zero = table[(table.lateral_m == 0) & (table.yaw_deg == 0)].iloc[0]
    assert zero.psnr_roi_db >= 30.0  # at the recorded pose only the video compression separates them
    assert table.psnr_roi_db.iloc[2] < zero.psnr_roi_db  # 1.5 m off the recorded path is worse
    assert "psnr_roi_db" in capsys.readouterr().out


def test_bench_fidelity_without_world(tmp_path, capsys):
    from vista_fixtures import write_tiny_trace

    from avlib.bench import fidelity

    parser = argparse.ArgumentParser()
    fidelity.add_arguments(parser)
    path = write_tiny_trace(tmp_path / "real")
    assert fidelity.run(parser.parse_args([str(path), "--out", str(tmp_path)])) == 2
    assert "avlib_world.json" in capsys.readouterr().out
