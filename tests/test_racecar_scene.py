"""Racecar tracks: generated shapes, centre-line geometry, progress, and Racecar-Gym scene folders."""

from __future__ import annotations

import os

import numpy as np
import pytest
import yaml
from racecar_export import write_scene_folder
from racecar_scene_fixtures import HALF_WIDTH, RADIUS, npz_with_header, starting_poses, write_racecar_gym_folder
from scipy.spatial import cKDTree

from avlib.envs.racecar import scene_folder
from avlib.envs.racecar.driver import PurePursuit, drive
from avlib.envs.racecar.env import RacecarLaneEnv
from avlib.envs.racecar.progress import LapCounter
from avlib.envs.racecar.scene_folder import SceneFolderError
from avlib.envs.racecar.track import MIN_RADIUS_M, SHAPES, TrackCenterline, generate_track, self_clearance


@pytest.mark.parametrize("shape", SHAPES)
def test_generated_tracks_are_valid_and_seeded(shape):
    line = generate_track(shape, 0)
    assert 40.0 < line.length < 80.0
    assert np.max(np.abs(line.curvature())) <= 1.0 / MIN_RADIUS_M
    assert self_clearance(line) >= 3.4
    np.testing.assert_allclose(line.xy[0], [0.0, 0.0], atol=1e-9)
    assert line.tangent[0] @ [1.0, 0.0] > 0.99
    np.testing.assert_array_equal(line.xy, generate_track(shape, 0).xy)
    assert not np.array_equal(line.xy, generate_track(shape, 1).xy)


def test_austria_mixes_fast_and_tight_corners():
    k = np.abs(generate_track("austria", 0).curvature())
    assert np.mean(k < 0.05) > 0.3  # long straights and fast sweepers
    tight = k > 1 / 3.5
    assert np.sum(np.diff(tight.astype(int)) == 1) >= 2  # at least two separate tight corners


def test_projection_arc_length_and_signed_offset():
    theta = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    circle = TrackCenterline.from_points(np.column_stack([5 * np.cos(theta), 5 * np.sin(theta)]), 1.0)
    assert circle.length == pytest.approx(2 * np.pi * 5, rel=1e-3)
    s, d, _ = circle.project(np.array([0.0, 4.5]))  # a quarter turn on, 0.5 m towards the centre (left)
    assert s == pytest.approx(circle.length / 4, abs=0.02) and d == pytest.approx(0.5, abs=1e-3)
    _, d, _ = circle.project(np.array([0.0, -5.6]))
    assert d == pytest.approx(-0.6, abs=1e-3)


def test_lap_counter_is_signed_and_wraps_at_the_line():
    theta = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    line = TrackCenterline.from_points(np.column_stack([5 * np.cos(theta), 5 * np.sin(theta)]), 1.0)
    counter = LapCounter(line, line.xy[0])
    for a in np.linspace(0, 2.2 * np.pi, 300)[1:]:
        counter.update(np.array([5 * np.cos(a), 5 * np.sin(a)]))
    assert counter.lap == 1 and counter.driven_m == pytest.approx(2.2 * np.pi * 5, rel=1e-3)
    back = LapCounter(line, line.xy[0])
    for a in np.linspace(0, -0.5, 50)[1:]:
        back.update(np.array([5 * np.cos(a), 5 * np.sin(a)]))
    assert back.driven_m == pytest.approx(-2.5, rel=1e-2) and back.best_m == 0.0 and back.wrong_way


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    line = generate_track("oval", 2)
    return write_scene_folder(tmp_path_factory.mktemp("scenes") / "testoval", line, wall_distance=1.4), line


def test_scene_folder_loads_and_is_drivable(scene):
    folder, line = scene
    env = RacecarLaneEnv(track=str(folder), image_size=16)
    dist, _ = cKDTree(line.xy).query(env.track.xy)
    assert dist.max() < 0.1 and env.track.length == pytest.approx(line.length, rel=0.01)
    assert np.all(np.abs(env.track.half_width - 1.4) < 0.1)
    infos, _ = drive(env, PurePursuit(env))
    assert infos[-1]["terminal"] == "finished" and infos[-1]["completion"] == 1.0
    env.close()


def _broken_copy(scene, tmp_path, name="broken"):
    import shutil

    folder, _ = scene
    target = tmp_path / name
    shutil.copytree(folder, target)
    for suffix in (".yml", ".sdf"):
        (target / f"testoval{suffix}").rename(target / f"{name}{suffix}")
    _edit(target / f"{name}.yml", "sdf: testoval.sdf", f"sdf: {name}.sdf")
    return target


def _edit(path, old, new):
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new))


def test_missing_mesh_names_the_file(scene, tmp_path):
    folder = _broken_copy(scene, tmp_path)
    (folder / "meshes" / "Walls.obj").unlink()
    with pytest.raises(SceneFolderError, match=r"Walls\.obj: mesh file missing"):
        RacecarLaneEnv(track=str(folder))


def test_bad_yml_names_the_file(scene, tmp_path):
    folder = _broken_copy(scene, tmp_path)
    (folder / "broken.yml").write_text("resolution: [0.05\norigin: {")
    with pytest.raises(SceneFolderError, match=r"broken\.yml: not valid YAML"):
        RacecarLaneEnv(track=str(folder))
    (folder / "broken.yml").write_text("resolution: -1\norigin: [0, 0, 0]\n")
    with pytest.raises(SceneFolderError, match=r"broken\.yml: 'resolution' must be a positive"):
        RacecarLaneEnv(track=str(folder))


def test_wrong_map_keys_name_the_file(scene, tmp_path):
    folder = _broken_copy(scene, tmp_path)
    np.savez(folder / "maps" / "maps.npz", progress=np.zeros((4, 4)), drivable_area=np.ones((4, 4)))
    with pytest.raises(SceneFolderError, match=r"maps\.npz: missing array\(s\) norm_distance_from_start"):
        RacecarLaneEnv(track=str(folder))


def test_sdf_without_walls_model_names_the_file(scene, tmp_path):
    folder = _broken_copy(scene, tmp_path)
    sdf = folder / "broken.sdf"
    sdf.write_text(sdf.read_text().replace('name="walls"', 'name="barriers"'))
    with pytest.raises(SceneFolderError, match=r"broken\.sdf: no model named 'walls'"):
        RacecarLaneEnv(track=str(folder))
    (folder / "broken.sdf").unlink()
    with pytest.raises(SceneFolderError, match=r"broken\.sdf: missing"):
        RacecarLaneEnv(track=str(folder))


def test_scene_folder_with_finish_line_pixels_at_one(scene, tmp_path):
    """Racecar-Gym's progress maps set the finish-line pixels to 1.0; the centre line must not fold back there."""
    folder = _broken_copy(scene, tmp_path, "finish")
    path = folder / "maps" / "maps.npz"
    with np.load(path) as npz:
        maps = {k: npz[k] for k in npz.files}
    progress = maps["norm_distance_from_start"]
    progress[(progress > 0) & (progress < 0.004)] = 1.0
    np.savez(path, **maps)
    env = RacecarLaneEnv(track=str(folder), image_size=16)
    dist, _ = cKDTree(scene[1].xy).query(env.track.xy)
    assert dist.max() < 0.1 and env.track.length == pytest.approx(scene[1].length, rel=0.01)
    env.close()


def test_export_writes_racecar_gym_layout(scene):
    folder, line = scene
    spec = yaml.safe_load((folder / "testoval.yml").read_text())
    assert list(spec) == ["name", "sdf", "map", "physics", "simulation"] and spec["sdf"] == "testoval.sdf"
    assert {k: spec["map"][k] for k in ("resolution", "maps", "starting_grid", "checkpoints")} == {
        "resolution": 0.05, "maps": "maps/maps.npz", "starting_grid": "maps/starts.npz", "checkpoints": 5}
    with np.load(folder / "maps" / "starts.npz") as npz:
        data = npz["data"]
    assert data.shape == (4, 6)
    np.testing.assert_allclose(data[0, [0, 1, 5]], [*line.xy[0], np.arctan2(line.tangent[0, 1], line.tangent[0, 0])])


@pytest.fixture
def ring(tmp_path):
    """A scene folder in Racecar-Gym's own layout, written from the format's definition (not by avlib's export)."""
    return write_racecar_gym_folder(tmp_path / "scenes")


def test_racecar_gym_folder_drives_a_lap(ring):
    env = RacecarLaneEnv(track=str(ring), image_size=16)
    assert env.track.length == pytest.approx(2 * np.pi * RADIUS, rel=0.01)
    assert np.all(np.abs(np.hypot(env.track.xy[:, 0], env.track.xy[:, 1] - RADIUS) - RADIUS) < 0.05)
    assert np.all(np.abs(env.track.half_width - HALF_WIDTH) < 0.25) and env._world.scene.checkpoints == 5
    infos, _ = drive(env, PurePursuit(env))
    assert infos[-1]["terminal"] == "finished" and infos[-1]["completion"] == 1.0
    env.close()


def test_grid_start_comes_from_starting_grid(ring):
    car0 = starting_poses()[0]
    env = RacecarLaneEnv(track=str(ring), image_size=16)
    env.reset(options={"mode": "grid"})
    xy, yaw, _ = env.car_pose()
    assert np.hypot(*(xy - car0[:2])) < 0.03 and yaw == pytest.approx(car0[5], abs=1e-6)
    env.reset(seed=3)  # grid_jitter: up to 1 m on along the line from car 0, a little sideways
    assert np.hypot(*(env.car_pose()[0] - car0[:2])) < 1.1
    env.close()
    _edit(ring / "ring.yml", "  starting_grid: maps/starts.npz\n", "")
    env = RacecarLaneEnv(track=str(ring), image_size=16)
    env.reset(options={"mode": "grid"})
    xy, yaw, _ = env.car_pose()
    assert np.hypot(*xy) < 0.1 and abs(yaw) < 0.05  # where norm_distance_from_start begins
    env.close()


def test_earlier_avlib_layout_still_loads(scene, tmp_path):
    folder = _broken_copy(scene, tmp_path, "flat")
    (folder / "flat.yml").write_text("resolution: 0.05\norigin: [{:.6f}, {:.6f}, 0.0]\ncheckpoints: 5\n".format(
        *yaml.safe_load((scene[0] / "testoval.yml").read_text())["map"]["origin"][:2]))
    env = RacecarLaneEnv(track=str(folder), image_size=16)
    assert env.track.length == pytest.approx(scene[1].length, rel=0.01) and env._world.scene.grid_start == (0, 0, 0)
    env.close()


def _outside_copy(ring, relpath):
    """A copy of ``ring/relpath`` in a folder beside the scene folder; returns its absolute path."""
    target = ring.parent.parent / "outside" / relpath
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes((ring / relpath).read_bytes())
    return target


@pytest.mark.parametrize("file, field, relpath, new", [
    ("ring.sdf", "'walls' collision mesh <uri>", "meshes/Walls.obj", "{abs}"),
    ("ring.sdf", "'walls' collision mesh <uri>", "meshes/Walls.obj", "file://{abs}"),
    ("ring.sdf", "'walls' collision mesh <uri>", "meshes/Walls.obj", "../../outside/meshes/Walls.obj"),
    ("ring.yml", "'sdf'", "ring.sdf", "../../outside/ring.sdf"),
    ("ring.yml", "'map.maps'", "maps/maps.npz", "{abs}"),
    ("ring.yml", "'map.starting_grid'", "maps/starts.npz", "../../outside/maps/starts.npz"),
])
def test_scene_paths_stay_inside_the_folder(ring, file, field, relpath, new):
    """A path in the .sdf or .yml naming a real, valid file outside the scene folder is refused, not read."""
    outside = _outside_copy(ring, relpath)
    old = f"<uri>{relpath}" if file == "ring.sdf" else f": {relpath}"
    new = f"<uri>{new}" if file == "ring.sdf" else f": {new}"
    _edit(ring / file, old, new.format(abs=outside))
    with pytest.raises(SceneFolderError) as err:
        RacecarLaneEnv(track=str(ring))
    message = str(err.value)
    assert message.startswith(f"{ring / file}: ") and field in message and ", outside the scene folder" in message
    assert "\n" not in message


def test_a_link_out_of_the_folder_is_refused(ring):
    outside = _outside_copy(ring, "meshes/Walls.obj")
    (ring / "meshes" / "Walls.obj").unlink()
    os.symlink(outside, ring / "meshes" / "Walls.obj")
    with pytest.raises(SceneFolderError, match=r"ring\.sdf: model 'walls' collision mesh <uri> is 'meshes/Walls\.obj', "
                                               "a link to outside the scene folder"):
        RacecarLaneEnv(track=str(ring))


def test_error_messages_cut_what_they_quote(ring):
    _edit(ring / "ring.sdf", "<uri>meshes/Walls.obj", "<uri>" + "../" * 200 + "Walls.obj")
    with pytest.raises(SceneFolderError, match=r"is '\.\./\.\./.*\.\.\., outside") as err:
        RacecarLaneEnv(track=str(ring))
    assert len(str(err.value)) < len(str(ring)) + 250


@pytest.mark.parametrize("archive, key, shape, descr, message", [
    ("maps.npz", "drivable_area", (40000, 40000), "<f8", r"'drivable_area' has shape \(40000, 40000\) = 1,600,000,000 cells"),
    ("maps.npz", "drivable_area", (300, 300), "|O", r"'drivable_area' holds 'object' values"),
    ("starts.npz", "data", (10**9, 6), "<f8", r"'data' has shape \(1000000000, 6\) = 6,000,000,000 cells, over the 384-cell"),
])
def test_npz_sizes_are_checked_before_loading(ring, archive, key, shape, descr, message):
    path = ring / "maps" / archive
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files if k != key}
    npz_with_header(path, arrays, key, shape, descr)
    with pytest.raises(SceneFolderError, match=rf"{archive}: {message}"):
        RacecarLaneEnv(track=str(ring))


@pytest.mark.parametrize("layout", ["racecar_gym", "earlier_avlib"])
def test_resolution_is_bounded(ring, layout):
    if layout == "racecar_gym":
        _edit(ring / "ring.yml", "resolution: 0.05", "resolution: 1.0e-6")
    else:
        (ring / "ring.yml").write_text("resolution: 1.0e-6\norigin: [-8.05, -1.95, 0.0]\n")
    field = "map.resolution" if layout == "racecar_gym" else "resolution"
    with pytest.raises(SceneFolderError, match=rf"ring\.yml: '{field}' must be a positive number of metres per pixel, "
                                               r"0\.005 to 0\.5 \(Racecar-Gym's tracks: 0\.05\), got 1e-06"):
        RacecarLaneEnv(track=str(ring))


def test_centre_line_length_is_bounded(ring, monkeypatch):
    monkeypatch.setattr(scene_folder, "MAX_TRACK_M", 20.0)
    with pytest.raises(SceneFolderError, match=r"maps\.npz: the centre line is 38 m long, over the 20 m limit"):
        RacecarLaneEnv(track=str(ring))


@pytest.mark.parametrize("old, new, message", [
    ("checkpoints: 5", "checkpoints: 0", r"ring\.yml: 'map\.checkpoints' must be a whole number from 1 to 1000, got 0"),
    ("checkpoints: 5", "checkpoints: 2.5", r"'map\.checkpoints' must be a whole number from 1 to 1000, got 2\.5"),
    ("origin: [-8.05, -1.95, 0.0]", "origin: [.nan, 0]", r"'map\.origin' must be a list \[x, y, z\] of numbers"),
])
def test_bad_map_fields_name_the_field(ring, old, new, message):
    _edit(ring / "ring.yml", old, new)
    with pytest.raises(SceneFolderError, match=message):
        RacecarLaneEnv(track=str(ring))


def test_starting_grid_off_the_lane_is_refused(ring):
    poses = starting_poses()
    poses[0, :2] = [0.0, RADIUS]  # the ring's centre, inside the inner wall
    np.savez(ring / "maps" / "starts.npz", data=poses)
    with pytest.raises(SceneFolderError, match=r"starts\.npz: car 0's start \(0\.00, 6\.00\) is off the lane"):
        RacecarLaneEnv(track=str(ring))


def test_mesh_materials_stay_inside_the_folder(ring):
    outside = ring.parent.parent / "outside.mtl"
    outside.write_text("newmtl m\nKd 1 1 1\n")
    walls = ring / "meshes" / "Walls.obj"
    walls.write_text(f"mtllib {outside}\n" + walls.read_text())
    with pytest.raises(SceneFolderError, match=r"Walls\.obj: mtllib is '/.*outside\.mtl', outside the scene folder"):
        RacecarLaneEnv(track=str(ring))
    (ring / "meshes" / "Walls.mtl").write_text("newmtl m\nmap_Kd -s 1 1 1 ../../../texture.png\n")
    walls.write_text(walls.read_text().replace(f"mtllib {outside}", "mtllib Walls.mtl"))
    with pytest.raises(SceneFolderError, match=r"Walls\.mtl: texture map is '\.\./\.\./\.\./texture\.png', outside"):
        RacecarLaneEnv(track=str(ring))
