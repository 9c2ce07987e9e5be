"""The trace recorder: a drive through the PyBullet road world into a VISTA trace, at tiny sizes."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from vista_fixtures import TINY, frame_cache_dir, record_tiny_trace, recorded_straight  # noqa: F401

from avlib.envs.vista.lighting import PRESETS
from avlib.envs.vista.roads import LANE_WIDTH, road_centerline
from avlib.envs.vista.trace import CameraParams, Trace, TraceError
from avlib.envs.vista.world import RoadWorld


def test_recording_is_a_valid_trace_with_its_world(recorded_straight, frame_cache_dir):  # noqa: F811
    trace = Trace.load(recorded_straight)
    assert trace.num_frames == 30 and trace.camera == CameraParams.rig(*TINY)
    assert trace.good_frames.all() and len(trace.segments) == 1
    speeds = trace.f_speed(trace.frame_times)
    assert np.all((speeds >= 8.0) & (speeds <= 12.0))
    world = RoadWorld.load(recorded_straight)
    poses = world.human_poses
    assert poses.shape == (30, 3) and np.array_equal(world.frame_times, trace.frame_times)
    # The human keeps to the right lane of the straight road (centre y = -2 m), heading along +x.
    s, lateral, _ = world.centerline.project(poses[:, :2])
    assert np.all(np.abs(lateral + LANE_WIDTH / 2) < 0.5) and np.all(np.diff(s) > 0)
    assert np.all(np.abs(poses[:, 2]) < 0.1)
    # Poses, speed and yaw rate agree: the distance driven between frames is speed * dt.
    step = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    assert np.allclose(step, speeds[:-1] / 30.0, rtol=1e-6)
    assert np.allclose(np.diff(poses[:, 2]), (trace.f_curvature(trace.frame_times) * speeds)[:-1] / 30.0, atol=1e-6)


def test_render_view_reproduces_the_recorded_frames(recorded_straight, frame_cache_dir):  # noqa: F811
    trace = Trace.load(recorded_straight)
    world = RoadWorld.load(recorded_straight)
    frames = trace.frames()
    for k in (0, 29):
        view = world.render_view(world.human_poses[k], trace.camera)
        assert view.shape == (*TINY, 3) and view.dtype == np.uint8
        mse = np.mean((view.astype(float) - frames[k]) ** 2)
        assert 10 * math.log10(255**2 / mse) > 30, "the world file does not reproduce the recording"
    again = world.render_view(world.human_poses[5], trace.camera)
    assert np.array_equal(again, world.render_view(world.human_poses[5], trace.camera))
    assert world.render_view(world.human_poses[5], trace.camera, size=(50, 80)).shape == (50, 80, 3)
    world.close()


def test_lane_markings_land_where_the_camera_geometry_predicts(recorded_straight):  # noqa: F811
    world = RoadWorld.load(recorded_straight)
    cam = CameraParams.rig(200, 320)
    x, y, psi = 100.0, -2.6, 0.0  # 0.6 m right of the lane centre, on the straight road along +x
    img = world.render_view(np.array([x, y, psi]), cam).astype(int)
    white = (img.min(-1) > 170) & (img.max(-1) - img.min(-1) < 40)
    edge_y = -(LANE_WIDTH - 0.15)  # the right edge line's centre
    for v in (140, 160, 180):
        # Ground point seen by row v straight ahead; project the edge line at that distance.
        down = math.atan((v - cam.cy) / cam.fy) + cam.pitch
        dist = cam.height_m / math.tan(down)
        fwd = dist * math.cos(cam.pitch) + 0.0
        depth = dist * math.cos(cam.pitch) + cam.height_m * math.sin(cam.pitch)
        u = cam.cx + cam.fx * (y - edge_y) / depth
        cols = np.flatnonzero(white[v, int(cam.cx):]) + int(cam.cx)
        assert cols.size, f"no edge-line pixels in row {v}"
        near = cols[np.abs(cols - u) < 4]
        assert near.size and abs(near.mean() - u) <= 1.0, f"row {v}: line at {near.mean() if near.size else None}, " \
                                                            f"predicted {u:.2f} (fwd {fwd:.1f} m)"
    # Dashes of the centre line, seen from straight above it: painted where s mod 18 is in [0, 3) or [9, 12).
    x0 = 100.0
    img = world.render_view(np.array([x0, 0.0, 0.0]), cam).astype(int)
    rows = np.arange(int(cam.cy) + 10, cam.height)
    s = x0 + cam.height_m / np.tan(np.arctan((rows - cam.cy) / cam.fy) + cam.pitch)
    painted = img[rows, int(round(cam.cx))].min(-1) > 170
    phase = s % 18.0
    clear = (np.minimum(np.abs(phase - 3.0), np.abs(phase - 9.0)) > 0.3) & (np.abs(phase - 12.0) > 0.3) & (phase > 0.3)
    expected = (phase < 3.0) | ((phase >= 9.0) & (phase < 12.0))
    assert clear.sum() > 20 and np.array_equal(painted[clear], expected[clear])
    world.close()


def test_same_seed_same_trace_bit_for_bit(tmp_path, frame_cache_dir):  # noqa: F811
    a = record_tiny_trace(tmp_path / "a", road=2, seconds=0.5, size=(48, 80), lighting="dusk_glare", seed=3)
    b = record_tiny_trace(tmp_path / "b", road=2, seconds=0.5, size=(48, 80), lighting="dusk_glare", seed=3)
    c = record_tiny_trace(tmp_path / "c", road=2, seconds=0.5, size=(48, 80), lighting="dusk_glare", seed=4)
    for name in ("camera_front.avi", "camera_front.csv", "speed.csv", "imu.csv", "params.xml", "avlib_world.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert np.array_equal(Trace.load(a).frames(), Trace.load(b).frames())
    assert (a / "imu.csv").read_bytes() != (c / "imu.csv").read_bytes()
    assert (a / "recipe.json").read_bytes() == (b / "recipe.json").read_bytes()
    recipe_a, recipe_c = (json.loads((d / "recipe.json").read_text()) for d in (a, c))
    assert {k: v for k, v in recipe_a.items() if k != "seed"} == {k: v for k, v in recipe_c.items() if k != "seed"}
    assert (recipe_a["seed"], recipe_c["seed"], recipe_a["size"], recipe_a["lighting"]) == (3, 4, [48, 80], "dusk_glare")


def test_the_recipe_follows_the_settings_not_the_frames(tmp_path, frame_cache_dir, monkeypatch):  # noqa: F811
    """What the training stages depend on: frames off by one level in one pixel (as another CPU's last-bit
    differences make them) leave ``recipe.json`` as it was; the recorder's code digest is in it."""
    from avlib.envs.vista import recorder

    a = record_tiny_trace(tmp_path / "a", seconds=0.3, size=(32, 48))
    render = RoadWorld.render_view

    def off_by_one(self, pose, camera):
        frame = render(self, pose, camera)
        frame[5, 7, 1] ^= 1
        return frame

    monkeypatch.setattr(RoadWorld, "render_view", off_by_one)
    b = record_tiny_trace(tmp_path / "b", seconds=0.3, size=(32, 48))
    assert (a / "camera_front.avi").read_bytes() != (b / "camera_front.avi").read_bytes()
    assert (a / "recipe.json").read_bytes() == (b / "recipe.json").read_bytes()
    assert json.loads((a / "recipe.json").read_text())["recorder"] == recorder.code_version()


def test_roads_are_distinct_and_reverse_drives_the_other_way(tmp_path):
    one, two = road_centerline("1"), road_centerline("2")
    assert np.abs(one.points[1000] - two.points[1000]).max() > 50.0
    fwd = RoadWorld.load(record_tiny_trace(tmp_path / "f", road=1, seconds=0.3, size=(32, 48)))
    rev = RoadWorld.load(record_tiny_trace(tmp_path / "r", road=1, seconds=0.3, size=(32, 48), reverse=True))
    assert np.array_equal(fwd.road_line.points, rev.road_line.points) and fwd.objects == rev.objects
    # Reverse: the other end of the road, heading the other way, in the other lane.
    s_rev, lat_rev, _ = fwd.centerline.project(rev.human_poses[0, :2])
    assert s_rev > fwd.centerline.length - 100 and lat_rev > 1.0
    assert abs(math.remainder(rev.human_poses[0, 2] - fwd.human_poses[0, 2], 2 * math.pi)) > 2.0


def test_lighting_presets_differ_and_dusk_glare_has_the_sun_in_view(tmp_path):
    import typing

    from avlib.envs.vista.config import TraceRecording

    allowed = typing.get_args(typing.get_type_hints(TraceRecording)["lighting"])
    assert set(allowed) == set(PRESETS) and {"dusk_glare", "noon", "overcast", "morning"} <= set(PRESETS)
    cam = CameraParams.rig(200, 320)
    views = {}
    for name in ("dusk_glare", "noon", "overcast"):
        world = RoadWorld.load(record_tiny_trace(tmp_path / name, road=1, seconds=0.1, size=(32, 48), lighting=name))
        views[name] = world.render_view(world.human_poses[0], cam).astype(float)
        world.close()
    dusk = views["dusk_glare"]
    sky = dusk[: int(cam.cy - cam.fy * math.tan(cam.pitch))]  # rows above the horizon
    assert (sky.min(-1) > 245).sum() >= 4, "no saturated sun disc in the dusk_glare sky"
    assert dusk.std() < views["noon"].std(), "glare should lower the contrast"
    assert np.abs(views["noon"] - views["overcast"]).mean() > 5


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown lighting 'disco'.*dusk_glare"):
        record_tiny_trace(tmp_path / "x", lighting="disco")
    with pytest.raises(ValueError, match="road 3 is not one of"):
        record_tiny_trace(tmp_path / "x", road=3)
    with pytest.raises(ValueError, match="seconds"):
        record_tiny_trace(tmp_path / "x", seconds=0)
    assert not (tmp_path / "x").exists()


def test_prepare_traces_records_resumes_and_checks_raw(tmp_path, frame_cache_dir):  # noqa: F811
    from avlib import config
    from avlib.envs.vista.recorder import prepare_traces

    params = config.load()
    params.traces.size = (32, 48)
    params.profiles[params.profile].trace_seconds = 0.3
    out = tmp_path / "traces"
    paths = prepare_traces(params, out, progress=False, workers=2)
    assert [p.name for p in paths] == [r.name for r in params.traces.recordings]
    assert all(Trace.load(p).num_frames == 9 for p in paths) and (out / "contact_sheet.png").stat().st_size > 1000
    stamp = (paths[0] / "camera_front.avi").stat().st_mtime_ns
    assert prepare_traces(params, out, progress=False) == paths
    assert (paths[0] / "camera_front.avi").stat().st_mtime_ns == stamp, "an up-to-date trace was recorded again"
    recipe = paths[0] / "recipe.json"
    recipe.write_text(recipe.read_text().replace('"recorder": "', '"recorder": "0'))  # made by other recorder code
    prepare_traces(params, out, progress=False)
    assert (paths[0] / "camera_front.avi").stat().st_mtime_ns != stamp, "a trace of another recorder was kept"
    (out / "raw" / "broken").mkdir(parents=True)
    with pytest.raises(TraceError, match="broken"):
        prepare_traces(params, out, progress=False)


def test_cli_synth(tmp_path, capsys, monkeypatch):
    import avlib.cli

    monkeypatch.setattr(avlib.cli, "COMMANDS", {"traces": avlib.cli.COMMANDS["traces"]})
    out = tmp_path / "t"
    assert avlib.cli.main(["traces", "synth", str(out), "--road", "2", "--reverse", "--lighting", "morning",
                           "--seconds", "0.2", "--size", "32x48", "--seed", "5"]) == 0
    out_text = capsys.readouterr().out
    assert "6 frames at 32x48" in out_text and "frames/s recorded" in out_text
    assert Trace.load(out).num_frames == 6
    with pytest.raises(SystemExit) as info:
        avlib.cli.main(["traces", "synth", str(out), "--size", "32by48"])
    assert info.value.code == 2 and "not a size HxW" in capsys.readouterr().err


def test_centerline_project_at_and_offset():
    line = road_centerline("straight", 100.0)
    s, lat, heading = line.project(np.array([5.0, 1.0]))
    assert (s, lat, heading) == pytest.approx((5.0, 1.0, 0.0))  # lateral positive = left of the direction
    curvy = road_centerline("2", 600.0)
    right = curvy.offset(-2.0)
    xy, h = right.at(np.linspace(10, 590, 50))
    s, lat, hd = curvy.project(xy)
    assert np.allclose(lat, -2.0, atol=2e-3) and np.allclose(hd, h, atol=1e-2)
    assert np.allclose(curvy.reversed().project(xy)[1], 2.0, atol=2e-3)
    assert curvy.length == pytest.approx(600.0, abs=1.0)
