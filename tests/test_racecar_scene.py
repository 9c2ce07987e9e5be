"""Racecar tracks: generated shapes, centre-line geometry, progress, and Racecar-Gym scene folders."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from avlib.envs.racecar.driver import PurePursuit, drive
from avlib.envs.racecar.env import RacecarLaneEnv
from avlib.envs.racecar.export import write_scene_folder
from avlib.envs.racecar.progress import LapCounter
from avlib.envs.racecar.scene_folder import SceneFolderError
from avlib.envs.racecar.track import MIN_RADIUS_M, SHAPES, Centerline, generate_track, self_clearance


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
    circle = Centerline.from_points(np.column_stack([5 * np.cos(theta), 5 * np.sin(theta)]), 1.0)
    assert circle.length == pytest.approx(2 * np.pi * 5, rel=1e-3)
    s, d, _ = circle.project(np.array([0.0, 4.5]))  # a quarter turn on, 0.5 m towards the centre (left)
    assert s == pytest.approx(circle.length / 4, abs=0.02) and d == pytest.approx(0.5, abs=1e-3)
    _, d, _ = circle.project(np.array([0.0, -5.6]))
    assert d == pytest.approx(-0.6, abs=1e-3)


def test_lap_counter_is_signed_and_wraps_at_the_line():
    theta = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    line = Centerline.from_points(np.column_stack([5 * np.cos(theta), 5 * np.sin(theta)]), 1.0)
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
    return target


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
    with pytest.raises(SceneFolderError, match=r"maps\.npz: missing grid\(s\) norm_distance_from_start"):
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
