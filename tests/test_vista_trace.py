"""Trace I/O in VISTA's format: round trip, independently written traces, VISTA's rules, broken traces."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from vista_fixtures import TINY, frame_cache_dir, pattern_frames, tiny_trace, write_tiny_trace  # noqa: F401

from avlib.cli import main
from avlib.envs.vista.trace import CameraParams, Trace, TraceError


def test_rig_resized_matches_vista_sizes():
    cam = CameraParams.rig(400, 640)
    assert cam.roi == (180, 176, 270, 486) and (cam.roi[2] - cam.roi[0], cam.roi[3] - cam.roi[1]) == (90, 310)
    assert CameraParams.rig(200, 320).roi == (90, 88, 135, 243)
    assert cam.fx == pytest.approx(262.242074 * 640 / 960) and cam.cy == pytest.approx(285.741420 * 400 / 600)
    assert cam.height_m == pytest.approx(1.7653)
    assert np.degrees(cam.pitch) == pytest.approx(5.0, abs=1e-3)
    back = CameraParams(640, 400, 1, 1, 0, 0, quaternion=(0.0, 0.0, -math.sin(0.05), math.cos(0.05)))  # 0.1 rad down
    assert back.pitch == pytest.approx(0.1)
    assert np.allclose(cam.K, [[cam.fx, 0, cam.cx], [0, cam.fy, cam.cy], [0, 0, 1]])


def test_params_xml_round_trip_and_vista_layout(tmp_path):
    cam = CameraParams.rig(400, 640)
    cam.save(tmp_path / "params.xml")
    text = (tmp_path / "params.xml").read_text()
    assert 'name="position" value="0.0,1.7653,0.0"' in text and 'value="180,176,270,486"' in text
    assert CameraParams.load(tmp_path / "params.xml") == cam
    # VISTA lower-cases the document: upper-case tags and names parse the same.
    upper = text.replace("property", "PROPERTY").replace("name=", "Name=").replace("value=", "Value=")
    (tmp_path / "upper.xml").write_text(upper)
    assert CameraParams.load(tmp_path / "upper.xml") == cam


def test_round_trip(tmp_path, frame_cache_dir):  # noqa: F811
    n = 40
    yaw = np.linspace(-0.5, 0.5, n)
    write_tiny_trace(tmp_path / "t", n=n, speed=8.0, yaw_rate=yaw, labels=True)
    trace = Trace.load(tmp_path / "t")
    assert trace.num_frames == n and trace.camera == CameraParams.rig(*TINY)
    assert np.allclose(np.diff(trace.frame_times), 1 / 30, atol=2e-6)
    assert np.allclose(trace.f_speed(trace.frame_times), 8.0)
    assert np.allclose(trace.f_curvature(trace.frame_times), yaw / 8.0, atol=1e-6)
    assert trace.good_frames.all() and len(trace.segments) == 1 and trace.segments[0].tolist() == list(range(n))
    frames = trace.frames()
    assert frames.shape == (n, *TINY, 3) and frames.dtype == np.uint8
    err = np.abs(frames.astype(int) - pattern_frames(n)).mean()
    assert err < 4.0, f"decoded frames differ from the written RGB frames by {err:.2f} on average"
    assert isinstance(frames, np.memmap) and not frames.flags.writeable
    assert len(list(frame_cache_dir.rglob("*.npy"))) == 1
    again = Trace.load(tmp_path / "t").frames()
    assert np.array_equal(again, frames) and len(list(frame_cache_dir.rglob("*.npy"))) == 1
    half = trace.frames((50, 80))
    assert half.shape == (n, 50, 80, 3) and len(list(frame_cache_dir.rglob("*.npy"))) == 2
    s = trace.summary()
    assert s["frames"] == n and s["segments"] == 1
    assert s["duration_s"] == pytest.approx((n - 1) / 30, abs=1e-3)
    assert s["length_m"] == pytest.approx(8.0 * (n - 1) / 30, rel=1e-3)


def _write_vista_style(folder: Path, n: int = 60) -> np.ndarray:
    """A trace written the way VISTA's own tools lay it out, without avlib's writer."""
    folder.mkdir()
    h, w = TINY
    writer = cv2.VideoWriter(str(folder / "camera_front.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 30, (w, h))
    for frame in pattern_frames(n):
        writer.write(frame[:, :, ::-1].copy())
    writer.release()
    t = 1.6e9 + np.arange(n) / 30.0
    t[40:] += 0.5  # a recording gap: a new segment starts at frame 40
    speed = np.full(n, 9.0)
    speed[10:13] = 0.3  # a stop: frames 10-12 are not good, too short a gap to split
    with open(folder / "camera_front.csv", "w") as f:
        f.write("#frame_num,ros_time\n" + "".join(f"{i},{t[i]:.6f}\n" for i in range(n)))
    with open(folder / "speed.csv", "w") as f:
        # Row 20 logged twice, as real logs sometimes do: the repeat is dropped.
        f.write("# time,speed\n" + "".join(f"{t[i]:.6f},{speed[i]}\n" * (2 if i == 20 else 1) for i in range(n)))
    with open(folder / "imu.csv", "w") as f:
        f.write("#time,ax,ay,az,rx,ry,rz,qx,qy,qz,qw\n")
        f.write("".join(f"{t[i]:.6f},0,0,9.8,0,0,{0.9 if i == 30 else 0.18},0,0,0,1\n" for i in range(n)))
    with open(folder / "video_labels.csv", "w") as f:
        for i in range(n):
            weather = "fog" if 50 <= i < 55 else "dry"  # fails 'dry|rain|snow'
            f.write(f"{t[i]:.6f},day,{weather},highway,stable,straight,none\n")
    with open(folder / "params.xml", "w") as f:
        f.write('<?xml version="1.0"?>\n<rig><sensors><CAMERA Name="camera_front">\n')
        for k, v in {"width": w, "height": h, "fx": 43.7, "fy": 43.6, "cx": 83.1, "cy": 47.6, "distortion": "0,0,0,0,0",
                     "quaternion": "0.0,0.0,-0.0436194,0.9990482", "position": "0,1.7653,0", "yaw": 0,
                     "roi": "45,44,67,121", "roi_angle": 0}.items():
            f.write(f'<PROPERTY Name="{k}" Value="{v}"/>\n')
        f.write("</CAMERA></sensors></rig>\n")
    return t


def test_independent_vista_trace_loads_with_vista_rules(tmp_path, frame_cache_dir):  # noqa: F811
    t = _write_vista_style(tmp_path / "v")
    trace = Trace.load(tmp_path / "v")
    assert trace.camera.roi == (45, 44, 67, 121) and trace.camera.fx == pytest.approx(43.7)
    assert np.allclose(trace.frame_times, t, rtol=0, atol=1e-6)
    good = trace.good_frames
    assert not good[10:13].any() and not good[50:55].any() and good[:10].all() and good[55:].all()
    assert [s[0] for s in trace.segments] == [0, 40, 55]  # split at the 0.5 s gap and at the 5-frame label hole
    assert sum(s.size for s in trace.segments) == good.sum()
    # Curvature: 0.18 / 9 = 0.02; the 0.9 / 9 = 0.1 sample passes (< 1/3), 0.18 / 0.3 at the stop does not.
    assert trace.f_curvature(t[30]) == pytest.approx(0.1)
    assert trace.f_curvature(t[11]) == pytest.approx(0.02)
    assert trace.frames().shape == (60, *TINY, 3)


@pytest.mark.parametrize("breakage, expected", [
    (lambda p: (p / "speed.csv").unlink(), "speed.csv: missing"),
    (lambda p: (p / "camera_front.avi").unlink(), "camera_front.avi: missing"),
    (lambda p: (p / "params.xml").unlink(), "params.xml: missing"),
    (lambda p: (p / "camera_front.avi").write_bytes(b""), "camera_front.avi: empty file"),
    (lambda p: (p / "camera_front.avi").write_bytes(b"RIFF not a video" * 64), "camera_front.avi: "),
    (lambda p: _drop_last_line(p / "camera_front.csv"), "camera_front.csv: 29 rows but"),
    (lambda p: _edit(p / "camera_front.csv", "#frame_num,ros_time\n", ""), "camera_front.csv line 1"),
    (lambda p: _edit(p / "speed.csv", "# time,speed", "time,speed"), "speed.csv line 1"),
    (lambda p: _edit(p / "imu.csv", "0.00000000", "nan", count=1), "imu.csv line 2: NaN"),
    (lambda p: _edit(p / "params.xml", 'value="0.0,1.7653,0.0"', 'value="0 1.7653 0"'), "comma-separated"),
    (lambda p: _edit(p / "params.xml", '<property name="fx"', '<property name="focal"'), "'fx' is missing"),
    (lambda p: _edit(p / "params.xml", "</rig>", ""), "params.xml: not readable XML"),
    (lambda p: _edit(p / "params.xml", 'value="45,44,67,121"', 'value="45,44,167,121"'), "roi (45, 44, 167, 121) is not in"),
    (lambda p: shutil.rmtree(p), "not a trace folder"),
    (lambda p: _swap_rows(p / "speed.csv", 3, 4), "speed.csv data row 4: time goes backwards"),
])
def test_broken_trace_gives_one_clear_error(tiny_trace, breakage, expected):  # noqa: F811
    breakage(tiny_trace)
    with pytest.raises(TraceError) as info:
        Trace.load(tiny_trace)
    assert expected in str(info.value) and str(tiny_trace) in str(info.value)


def test_truncated_video_fails_on_decode(tiny_trace):  # noqa: F811
    data = (tiny_trace / "camera_front.avi").read_bytes()
    (tiny_trace / "camera_front.avi").write_bytes(data[: len(data) // 2])
    with pytest.raises(TraceError, match="camera_front.avi"):
        Trace.load(tiny_trace).frames()


def _swap_rows(path: Path, i: int, j: int) -> None:
    lines = path.read_text().splitlines(keepends=True)
    lines[i], lines[j] = lines[j], lines[i]
    path.write_text("".join(lines))


def _drop_last_line(path: Path) -> None:
    path.write_text("".join(path.read_text().splitlines(keepends=True)[:-1]))


def _edit(path: Path, old: str, new: str, count: int = -1) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, count))


def test_cli_check(tiny_trace, capsys, monkeypatch):  # noqa: F811
    import avlib.cli

    # Only this command's module: the CLI test of the whole parser lives in test_cli.py.
    monkeypatch.setattr(avlib.cli, "COMMANDS", {"traces": avlib.cli.COMMANDS["traces"]})
    assert main(["traces", "check", str(tiny_trace)]) == 0
    out = capsys.readouterr().out
    assert "30 frames at 100x160" in out and "1 segment" in out
    (tiny_trace / "speed.csv").unlink()
    assert main(["traces", "check", str(tiny_trace)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "speed.csv: missing" in err


def test_written_trace_parses_the_way_vista_reads_it(tiny_trace):  # noqa: F811
    """VISTA 2.0.6 reads speed/imu with genfromtxt and no skip, camera_front.csv skipping one line, labels headerless."""
    import csv
    import xml.etree.ElementTree as ET

    speed = np.genfromtxt(tiny_trace / "speed.csv", delimiter=",")
    imu = np.genfromtxt(tiny_trace / "imu.csv", delimiter=",")
    frames = np.genfromtxt(tiny_trace / "camera_front.csv", delimiter=",", skip_header=1, dtype=np.float64)
    assert speed.shape == (30, 2) and imu.shape == (30, 11) and frames.shape == (30, 2)
    assert np.isfinite(speed).all() and np.isfinite(imu).all() and np.array_equal(frames[:, 0], np.arange(30))
    assert np.allclose(imu[:, 0], frames[:, 1]) and np.allclose(speed[:, 1], 10.0)
    root = ET.fromstring(ET.tostring(ET.parse(tiny_trace / "params.xml").getroot()).lower())
    cam = {c.get("name"): c for c in root.findall("sensors/camera")}["camera_front"]
    props = {p.get("name"): p.get("value") for p in cam.findall("property")}
    for key in ("position", "quaternion", "roi", "distortion"):
        [float(v) for v in props[key].split(",")]
    assert int(props["width"]) == 160 and int(props["height"]) == 100

    labelled = write_tiny_trace(tiny_trace.parent / "labelled", labels=True)
    with open(labelled / "video_labels.csv") as fh:
        rows = list(csv.DictReader(fh, fieldnames=["timestamp", "time_of_day", "weather", "road_type", "maneuver",
                                                   "direction", "tag"]))
    assert len(rows) == 30 and all(float(r["timestamp"]) > 0 and r["tag"] for r in rows)


def test_cli_check_defaults_to_every_trace(tmp_path, monkeypatch, capsys, frame_cache_dir):  # noqa: F811
    import avlib.cli
    from avlib import paths

    monkeypatch.setattr(avlib.cli, "COMMANDS", {"traces": avlib.cli.COMMANDS["traces"]})
    root = tmp_path / "traces"
    for name, value in (("TRACES", root), ("SYNTHETIC_TRACES", root / "synthetic"), ("RAW_TRACES", root / "raw")):
        monkeypatch.setattr(paths, name, value)
    assert main(["traces", "check"]) == 2 and "dvc repro trace_prep" in capsys.readouterr().err
    write_tiny_trace(root / "synthetic" / "a")
    write_tiny_trace(root / "raw" / "real", n=12)
    assert main(["traces", "check"]) == 0
    out = capsys.readouterr().out
    assert "synthetic/a: ok" in out and "raw/real: ok — 12 frames" in out and out.count("ok") == 2
