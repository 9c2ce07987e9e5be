"""FIXED_PLANE view synthesis and the obstacle car, against independently ray-cast views of a flat road."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vista_sim_fixtures import LINE_Y, plane_view, psnr

from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.dynamics import compose
from avlib.envs.vista.obstacle import GLASS, PAINTS, TYRE, ObstacleCar
from avlib.envs.vista.regions import Region, cnn_region, full_region, vit_region
from avlib.envs.vista.synthesis import CameraModel, synthesize

CAM = CameraParams.rig(400, 640)


@pytest.fixture(scope="module")
def source() -> np.ndarray:
    return plane_view(CAM, (0.0, 0.0, 0.0), supersample=2)


def crop(img: np.ndarray, region: Region) -> np.ndarray:
    y, x = int(region.y0), int(region.x0)
    return img[y:y + region.height, x:x + region.width]


def test_regions_match_vista_roi():
    reg = cnn_region(CAM)
    assert CAM.roi == (180, 176, 270, 486)
    assert (reg.y0, reg.x0, reg.height, reg.width, reg.scale) == (190, 176, 70, 310, 1.0)
    vit = vit_region(CAM)
    assert vit.shape == (144, 144) and vit.scale == pytest.approx(310 / 144)
    assert full_region(CAM).shape == (400, 640)


def test_zero_offset_is_the_recorded_frame(source):
    model = CameraModel(CAM)
    roi = synthesize(model, source, (0.0, 0.0, 0.0), cnn_region(CAM))
    assert np.array_equal(roi, crop(source, cnn_region(CAM)))
    assert np.array_equal(synthesize(model, source, (0.0, 0.0, 0.0), full_region(CAM)), source)


@pytest.mark.parametrize("rel", [(0.8, 0.0, 0.0), (-1.2, 0.5, 0.0), (0.0, 0.0, math.radians(6)), (0.6, 0.2, math.radians(-4))])
def test_offset_view_matches_true_plane_view(source, rel):
    """On a world that is one plane, the homography is the exact view (up to resampling)."""
    model = CameraModel(CAM)
    region = cnn_region(CAM)
    truth = plane_view(CAM, compose((0.0, 0.0, 0.0), *rel), supersample=2)
    assert psnr(synthesize(model, source, rel, region), crop(truth, region)) >= 32.0


def _line_columns(row: np.ndarray) -> list[float]:
    """Sub-pixel centres (intensity-weighted) of the bright lane-line runs in one image row."""
    bright = row.mean(1) > 180
    cols, out = np.flatnonzero(bright), []
    for run in np.split(cols, np.flatnonzero(np.diff(cols) > 1) + 1):
        if run.size:
            lo, hi = max(run[0] - 2, 0), min(run[-1] + 3, row.shape[0])
            w = np.clip(row[lo:hi].mean(1) - 110.0, 0, None)
            out.append(float((np.arange(lo, hi) * w).sum() / w.sum()))
    return out


def test_lane_lines_land_where_the_camera_geometry_predicts(source):
    """Ego 0.8 m right of the recorded pose on a straight road: each lane line's column, per ROI row, within 1 px."""
    lateral = 0.8
    region = cnn_region(CAM)
    view = synthesize(CameraModel(CAM), source, (lateral, 0.0, 0.0), region)
    th, h = CAM.pitch, CAM.height_m
    checked = 0
    for r in range(5, region.height, 8):
        v = region.y0 + r
        a = (v - CAM.cy) / CAM.fy
        dist = h * (math.cos(th) - a * math.sin(th)) / (a * math.cos(th) + math.sin(th))
        depth = dist * math.cos(th) + h * math.sin(th)
        # Lines at world y = +-LINE_Y; the ego camera is at y = -lateral; image x grows to the right.
        expected = sorted(CAM.cx - CAM.fx * (y + lateral) / depth - region.x0 for y in (LINE_Y, -LINE_Y))
        found = [c for c in _line_columns(view[r]) if 3 < c < region.width - 4]
        for e in expected:
            if 3 < e < region.width - 4:
                assert min(abs(f - e) for f in found) <= 1.0, (r, e, found)
                checked += 1
    assert checked >= 8


def test_vit_view_is_synthesized_at_144(source):
    view = synthesize(CameraModel(CAM), source, (0.0, 0.0, 0.0), vit_region(CAM))
    assert view.shape == (144, 144, 3)
    import cv2

    reg = vit_region(CAM)
    side = int(round(reg.scale * 144))
    ref = cv2.resize(source[int(reg.y0):int(reg.y0) + side, int(reg.x0):int(reg.x0) + side], (144, 144),
                     interpolation=cv2.INTER_LINEAR)
    assert psnr(view, ref) > 30.0


def test_native_size_frames_are_resampled_in_the_homography(source):
    """A trace stored at 200x320 gives the same 400x640-calibrated ROI as one stored at 400x640."""
    import cv2

    small = cv2.resize(source, (320, 200), interpolation=cv2.INTER_AREA)
    model = CameraModel(CAM, CameraParams.rig(200, 320))
    view = synthesize(model, small, (0.0, 0.0, 0.0), cnn_region(CAM))
    assert view.shape == (70, 310, 3)
    assert psnr(view, crop(source, cnn_region(CAM))) > 28.0


def _car_image(lateral: float, distance: float, paint: np.ndarray) -> tuple[np.ndarray, ObstacleCar]:
    image = np.zeros((400, 640, 3), np.uint8)
    car = ObstacleCar((distance, -lateral, 0.0), paint, recoloring_factor=0.0)
    car.draw(image, CameraModel(CAM), (0.0, 0.0, 0.0), full_region(CAM))
    return image, car


def test_obstacle_is_drawn_where_it_projects_with_occlusion_and_shading():
    paint = PAINTS[3]
    image, car = _car_image(0.0, 10.0, paint)
    model = CameraModel(CAM)
    uv = model.project(model.world_to_camera((0.0, 0.0, 0.0), car.vertices))
    drawn = np.argwhere(image.any(2))
    assert drawn.size
    assert drawn[:, 1].min() >= uv[:, 0].min() - 1 and drawn[:, 1].max() <= uv[:, 0].max() + 1
    assert abs(drawn[:, 1].mean() - CAM.cx) < 3.0
    # A point on the rear face in front of the rear wheel shows the body (drawn after the wheels), rear-lit.
    rear = model.project(model.world_to_camera((0, 0, 0), np.array([[7.5, 0.8, 0.5]])))[0]
    pixel = image[int(round(rear[1])), int(round(rear[0]))].astype(float)
    body_rear = np.flatnonzero(car._group == 4)[0]  # the first face of each box is its rear (-x) face
    rear_shade = car.shade[body_rear]
    assert np.allclose(pixel, np.clip(paint * rear_shade, 0, 255), atol=1.5)
    assert not np.allclose(pixel, TYRE * rear_shade, atol=5)
    # The cabin's rear (glass) is drawn over the body top behind it.
    cab = model.project(model.world_to_camera((0, 0, 0), np.array([[8.6, 0.0, 1.25]])))[0]
    cab_face = np.flatnonzero(car._group == 5)[0]
    assert np.allclose(image[int(round(cab[1])), int(round(cab[0]))], np.clip(GLASS * car.shade[cab_face], 0, 255),
                       atol=1.5)


def test_obstacle_recolouring_and_near_plane_clipping():
    grey = np.full((70, 310, 3), 200, np.uint8)
    region = cnn_region(CAM)
    model = CameraModel(CAM)
    # Ego half inside the car: faces cross the near plane and are clipped, not projected through the camera.
    car = ObstacleCar((1.0, 0.0, 0.3), PAINTS[0])
    assert car.draw(grey, model, (0.0, 0.0, 0.0), region)
    behind = ObstacleCar((-20.0, 0.0, 0.0), PAINTS[0])
    assert not behind.draw(np.zeros((70, 310, 3), np.uint8), model, (0.0, 0.0, 0.0), region)
    # Recolouring pulls a black car halfway toward a bright background.
    img = np.full((400, 640, 3), 200, np.uint8)
    ObstacleCar((10.0, 0.0, 0.0), PAINTS[0]).draw(img, model, (0.0, 0.0, 0.0), full_region(CAM))
    assert img.min() > 0.5 * 200 * 0.35 - 2


@pytest.mark.parametrize("rel", [(0.0, 0.0, math.radians(5)), (0.7, 0.0, math.radians(-3))])
def test_sky_and_ground_meet_at_the_horizon(source, rel):
    """The 144x144 window straddles the horizon: sky (rotation) and ground (plane) homographies both apply."""
    import cv2

    region = vit_region(CAM)
    view = synthesize(CameraModel(CAM), source, rel, region)
    truth = plane_view(CAM, compose((0.0, 0.0, 0.0), *rel), supersample=2)
    ref = cv2.warpPerspective(truth, region.to_full, (144, 144), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    split = int(np.ceil((CameraModel(CAM).horizon_row - region.y0 + 0.5) / region.scale - 0.5))
    assert 10 < split < 134
    seen = view.max(2) > 0  # disoccluded pixels stay black
    assert seen[:split].mean() > 0.8 and seen[split:].mean() > 0.8
    for rows, floor in ((slice(0, split - 2), 40.0), (slice(split + 2, 144), 35.0)):
        assert psnr(view[rows][seen[rows]], ref[rows][seen[rows]]) > floor


# -- the ``vista`` convention: VISTA 2.0.6's renderer as homographies ---------------------------------------------
VISTA_OFFSETS = [(0.0, 0.0, 0.0), (1.5, 0.0, math.radians(10)), (-1.5, 0.4, math.radians(-10)),
                 (0.75, 0.0, math.radians(-5)), (-0.75, 0.0, math.radians(5))]


def _road(camera: CameraParams) -> np.ndarray:
    from road_trace import render_frame

    return render_frame(camera, (0.0, 0.0, 0.0), 0.0, np.random.default_rng(0).random((256, 256)))


@pytest.mark.parametrize("size", [(400, 640), (600, 960)])
def test_vista_convention_matches_the_per_pixel_model(size):
    """Homographies + the sloping ground line give VISTA's per-pixel ray cast, on the ROI and across the horizon,
    for the 400x640 rig and the 600x960 one (principal point off-centre by 18 px and 14 px)."""
    from avlib.envs.vista_real.views import vista_homography_view

    cam = CameraParams.rig(*size)
    source = _road(cam)
    model = CameraModel(cam, convention="vista")
    i1, j1, i2, j2 = cam.roi
    horizon = int(cam.cy - cam.fy * math.tan(cam.pitch))
    windows = [Region(j1, i1, j2 - j1, i2 - i1), Region(0, horizon - 40, cam.width, 80)]
    band_seen = False
    for region in windows:
        y, x = int(region.y0), int(region.x0)
        rows, cols = slice(y, y + region.height), slice(x, x + region.width)
        for rel in VISTA_OFFSETS:
            ours = synthesize(model, source, rel, region)
            ref = vista_homography_view(cam, source, rel, rows, cols)
            assert np.abs(ours.astype(int) - ref).mean() <= 1.0, (region, rel)
            assert psnr(ours, ref) >= 40.0, (region, rel)
            line = model.ground_line(rel)
            ends = [line @ (0.0, r, 1.0) for r in (rows.start, rows.stop)] + [line @ (cols.stop, rows.start, 1.0)]
            band_seen |= min(ends) < 0.0 < max(ends)
    assert band_seen  # some window straddles the ground/far boundary
    # The zero-offset view is not the recorded frame: half a pixel shifted, mirrored by one column.
    assert not np.array_equal(synthesize(model, source, (0.0, 0.0, 0.0), full_region(cam)), source)


def test_conventions_default_and_bad_value(source):
    exact = synthesize(CameraModel(CAM), source, (0.6, 0.0, 0.05), cnn_region(CAM))
    assert np.array_equal(exact, synthesize(CameraModel(CAM, convention="exact"), source, (0.6, 0.0, 0.05), cnn_region(CAM)))
    assert CameraModel(CAM).convention == "exact" and CameraModel(CAM).rig is None
    with pytest.raises(ValueError, match="'pinhole'"):
        CameraModel(CAM, convention="pinhole")


def test_vista_convention_draws_objects_with_vistas_camera():
    """World points land where VISTA's object camera (node at position + [lat, 0, -long], Euler angles of the
    quaternion plus [0, yaw, 0], principal point at the image centre) projects them."""
    from scipy.spatial.transform import Rotation

    model = CameraModel(CAM, convention="vista")
    lat, lon, yaw = 0.8, 0.3, math.radians(7)
    ego = compose((0.0, 0.0, 0.0), lat, lon, yaw)  # the recorded pose at the origin, heading +x
    points = np.array([[12.0, 1.5, 0.0], [30.0, -3.0, 1.2], [8.0, 0.0, 0.4]])  # x forward, y left, z up
    # VISTA's scene axes: x right, y up, z back; its camera node pose (camera to scene).
    scene = np.stack([-points[:, 1], points[:, 2], -points[:, 0]], 1)
    rot = Rotation.from_euler("xyz", Rotation.from_quat(CAM.quaternion).as_euler("xyz") + [0.0, yaw, 0.0]).as_matrix()
    cam = (scene - np.array([lat, CAM.height_m, -lon])) @ rot  # rows: R^T (X - t)
    expected = np.stack([CAM.width / 2 - 0.5 + CAM.fx * cam[:, 0] / -cam[:, 2],
                         CAM.height / 2 - 0.5 - CAM.fy * cam[:, 1] / -cam[:, 2]], 1)
    uvw = np.concatenate([points, np.ones((3, 1))], 1) @ model.world_projection(ego, yaw_offset=yaw).T
    np.testing.assert_allclose(uvw[:, :2] / uvw[:, 2:], expected, atol=1e-6)
    np.testing.assert_allclose(model.project(model.world_to_camera(ego, points, yaw)), expected, atol=1e-6)
    np.testing.assert_allclose(model.rig.camera_rotation(yaw), rot, atol=1e-12)


def test_vista_convention_on_frames_recorded_larger():
    """A 600x960 recording synthesized at 400x640 matches VISTA's model fed the area-resized frame."""
    import cv2

    from avlib.envs.vista_real.views import vista_homography_view

    cam, native_cam = CameraParams.rig(400, 640), CameraParams.rig(600, 960)
    native = _road(native_cam)
    resized = cv2.resize(native, (640, 400), interpolation=cv2.INTER_AREA)
    model, region = CameraModel(cam, native_cam, convention="vista"), cnn_region(cam)
    for rel in VISTA_OFFSETS[:3]:
        ref = vista_homography_view(cam, resized, rel, slice(190, 260), slice(176, 486))
        assert psnr(synthesize(model, native, rel, region), ref) >= 35.0, rel
