"""FIXED_PLANE novel-view synthesis (VISTA's only implemented depth mode), as two homographies.

VISTA meshes every pixel of the recorded frame onto a ground plane (rays that miss it onto a far plane at
1000 m) and renders that mesh from the ego camera. For a scene made of one plane that is exactly a
homography per plane: ``H = K (R + t n^T / d) K^-1`` for pixels below the horizon (``n, d`` the ground
plane in camera axes) and the rotation-only ``K R K^-1`` for the sky (the far plane's parallax at 1000 m is
below a hundredth of a pixel). Pixels that map outside the recorded frame (disocclusions) stay black.

Two conventions (``CameraModel(convention=...)``):

- ``exact``: the pinhole geometry of the calibration, i.e. the physically true view of a flat world;
- ``vista``: what VISTA 2.0.6's renderer computes (:class:`VistaRig`): principal point at the image centre,
  mesh depth divided by 1.1, the rig quaternion applied as a scene rotation (a roll, for the RIG value) while
  the ground plane reads it as a pitch, vertices on integer pixels rendered at pixel centres with colours
  mirrored by one column, and yaw about the rolled camera's axis. Its ground and far planes are still one
  homography each; with the roll, the ground/far boundary is a sloping image line (:meth:`VistaScene.ground_line`).

Only the pixels an observation needs are computed: a :class:`~avlib.envs.vista.regions.Region` (an axis-aligned
window of the full frame, optionally scaled) is folded into the homography and ``cv2.warpPerspective`` writes straight into
an image of the region's size. Camera axes here are OpenCV's (x right, y down, z forward); the car frame
is (forward, left, up) with the camera ``height_m`` above the car's reference point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.regions import Region

CONVENTIONS = ("exact", "vista")
"""Synthesis conventions :class:`CameraModel` accepts (see the module docstring)."""
FAR_DEPTH = 10000.0 / 10.0
"""VISTA's depth for rays that miss the ground (``zfar / 10``)."""
MAIN_DEPTH_DIVISOR = 1.1
"""VISTA's ``k / 1.1`` "fronter order" hack for the main camera's mesh."""
_GL_TO_CV = np.diag([1.0, -1.0, -1.0])
"""OpenGL camera axes (x right, y up, z back) to OpenCV's (x right, y down, z forward), and back."""
_GL_FROM_CAR = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
"""Car axes (forward, left, up) to OpenGL axes (x right, y up, z back)."""


def _rotation_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _rotation_y(b: float) -> np.ndarray:
    """A rotation about y; in OpenGL axes (y up) a turn by ``b`` to the left."""
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rotation_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class VistaScene:
    """VISTA's FIXED_PLANE scene seen from one ego pose, in the background mesh's local axes (OpenGL).

    A mesh point ``X`` on plane ``(n, c)`` satisfies ``n . X = c``; ego pixel ``p`` (homogeneous, OpenCV pixel
    index coordinates of the full frame) looks along ``ray_from_pixel @ p`` from ``origin``. Each pixel shows
    the plane its ray meets first.
    """

    ray_from_pixel: np.ndarray
    """3x3: ego pixel to the ray direction of its centre."""
    origin: np.ndarray
    """The ego camera's centre."""
    pixel_from_point: np.ndarray
    """3x3: mesh point (homogeneous up to scale) to the recorded-frame pixel whose colour it carries."""
    ground: tuple[np.ndarray, float]
    """The ground plane ``(n, c)``, 1.1x nearer than the calibration's."""
    far: tuple[np.ndarray, float]
    """The far plane ``(n, c)`` that rays missing the ground hit."""


class VistaRig:
    """VISTA 2.0.6's view synthesis for one camera (at the synthesis size), from its conventions.

    VISTA's background mesh node and camera node are both posed with the rig position and quaternion; the
    camera node adds the ego offset (``[lat, 0, -long]``) and the Euler angles ``[0, yaw, 0]`` to those of the
    quaternion. Mesh vertex ``(u, v)`` sits at ``-k K_c^-1 [u, v, 1]`` (``K_c``: principal point at the image
    centre, ``k`` the ground-plane depth from the quaternion read as a pitch, or 1000 m, then divided by 1.1)
    and carries the colour of recorded pixel ``(w - 1 - u, v)``. The renderer samples pixel centres; objects
    are rendered by the same camera node with ``K_c`` (:meth:`camera_from_car`, :attr:`object_K`).

    Args:
        camera: the calibration at the synthesis size.
        to_source: 3x3 taking synthesis-size pixels to recorded-frame pixels (a resize), folded into
            :meth:`homographies`; default: frames at the synthesis size.
    """

    def __init__(self, camera: CameraParams, to_source: np.ndarray | None = None) -> None:
        from scipy.spatial.transform import Rotation

        w, h, fx, fy = camera.width, camera.height, camera.fx, camera.fy
        rotation = Rotation.from_quat(np.asarray(camera.quaternion, float))
        self.rig_T = rotation.as_matrix().T
        """Mesh-node rotation, inverted: scene axes to mesh-local axes."""
        ex, self._ey, ez = rotation.as_euler("xyz")  # VISTA adds the ego's [0, yaw, 0] to these
        self._rx, self._rz = _rotation_x(ex), _rotation_z(ez)
        # Pixel index p -> centre (p + 0.5) -> ray of VISTA's centred pinhole, in OpenGL axes (y up, looking down -z).
        ray_from_pixel = np.array([[1.0 / fx, 0.0, (0.5 - w / 2.0) / fx], [0.0, -1.0 / fy, (h / 2.0 - 0.5) / fy],
                                   [0.0, 0.0, -1.0]])
        self._left, self._right = self.rig_T @ self._rz, self._rx @ ray_from_pixel
        centred = np.array([[fx, 0.0, w / 2.0], [0.0, fy, h / 2.0], [0.0, 0.0, 1.0]])
        mirror = np.array([[-1.0, 0.0, w - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
        self.pixel_from_point = mirror @ centred
        self._to_source = self.pixel_from_point if to_source is None else to_source @ self.pixel_from_point
        n = camera.ground_normal
        self.ground = (n, -float(np.asarray(camera.position) @ n) / MAIN_DEPTH_DIVISOR)
        self.far = (np.array([0.0, 0.0, 1.0]), -FAR_DEPTH / MAIN_DEPTH_DIVISOR)
        self.object_K = np.array([[fx, 0.0, w / 2.0 - 0.5], [0.0, fy, h / 2.0 - 0.5], [0.0, 0.0, 1.0]])
        """Intrinsics, in pixel index coordinates, of the camera VISTA renders objects with."""

    def camera_rotation(self, yaw: float) -> np.ndarray:
        """The camera node's rotation (camera axes to scene axes) at a yaw offset from the recorded pose:
        extrinsic x-y-z Euler angles, the quaternion's plus ``[0, yaw, 0]``."""
        return self._rz @ _rotation_y(self._ey + yaw) @ self._rx

    def _rays_and_origin(self, relative: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """(3x3 ego pixel to mesh-local ray, ego camera centre in mesh-local axes) at ``relative``."""
        lat, lon, yaw = relative
        rays = self._left @ _rotation_y(self._ey + yaw) @ self._right
        return rays, lat * self.rig_T[:, 0] - lon * self.rig_T[:, 2]

    def scene(self, relative: tuple[float, float, float]) -> VistaScene:
        """The scene at ``relative = (lateral, longitudinal, yaw)`` from the recorded pose."""
        rays, origin = self._rays_and_origin(relative)
        return VistaScene(ray_from_pixel=rays, origin=origin, pixel_from_point=self.pixel_from_point,
                          ground=self.ground, far=self.far)

    def homographies(self, relative: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ground, far) homographies from ego pixels to recorded-frame pixels, and the ground line.

        A ray ``r`` from ``o`` meets the plane ``n . X = c`` at ``X = o + (c - n.o) / (n.r) r``, proportional
        to ``(o n^T + (c - n.o) I) r``; projected by ``P`` that is ``(P o)(n^T R) + (c - n.o) P R`` for the ray
        matrix ``R``: one homography per plane. The line ``l`` has ``l . p <= 0`` exactly where the ground is
        met first: both planes lie below or ahead (``a = c - n.o < 0``), so for a forward ray
        ``a_g / (n_g.r) <= a_f / (n_f.r)`` becomes ``(a_g n_f - a_f n_g) . r <= 0`` after multiplying by the
        positive ``(n_g.r)(n_f.r)``; a ray that misses the ground fails it too. (The far plane's normal is z.)
        """
        rays, o = self._rays_and_origin(relative)
        Po, PR = (self._to_source @ o)[:, None], self._to_source @ rays
        n_g, c_g = self.ground
        n_g_rays = n_g @ rays
        a_g, a_f = c_g - n_g @ o, self.far[1] - o[2]
        return Po * n_g_rays + a_g * PR, Po * rays[2] + a_f * PR, a_g * rays[2] - a_f * n_g_rays

    def camera_from_car(self, yaw: float) -> np.ndarray:
        """3x3: ego car axes (forward, left, up) to the object camera's OpenCV axes, at a yaw offset ``yaw``.

        The camera node turns by ``yaw`` on top of the quaternion's rotation about the recorded view's axes,
        so the car-to-camera rotation depends on the offset, not only on the car's heading.
        """
        return _GL_TO_CV @ self.camera_rotation(yaw).T @ _rotation_y(yaw) @ _GL_FROM_CAR


class CameraModel:
    """The trace camera mounted on a car: projections and plane-induced homographies between poses.

    Args:
        camera: the calibration at the size views are synthesized at (VISTA's ``config['size']``).
        source: the calibration of the recorded frames, if they are stored at another size. The resize VISTA
            applies to the video (pixel centres aligned, as ``cv2.resize``) is folded into the homographies, so
            frames are sampled once, at their native resolution.
        convention: ``"exact"`` (the calibration's pinhole geometry) or ``"vista"`` (VISTA 2.0.6's renderer,
            :class:`VistaRig`); see the module docstring.
    """

    def __init__(self, camera: CameraParams, source: CameraParams | None = None, convention: str = "exact") -> None:
        if convention not in CONVENTIONS:
            raise ValueError(f"synthesis convention {convention!r} is not one of {', '.join(map(repr, CONVENTIONS))}")
        self.convention = convention
        self.camera = camera
        self.K = camera.K
        self.K_inv = np.linalg.inv(self.K)
        source = source or camera
        sx, sy = source.width / camera.width, source.height / camera.height
        resize = np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])
        self.resize = resize
        """Synthesis-size pixels to recorded-frame pixels (centres aligned)."""
        self.K_src = resize @ self.K
        """Synthesis-size camera pixels to recorded-frame pixels, after the camera's own projection."""
        self.height_m = camera.height_m
        self.pitch = camera.pitch
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        # Rows: camera x, y, z in car axes (forward, left, up); orthonormal.
        self.P = np.array([[0.0, -1.0, 0.0], [-s, 0.0, -c], [c, 0.0, -s]])
        self.normal = np.array([0.0, c, s])
        """World down in camera axes: ground points X satisfy normal . X = height_m."""
        self.horizon_row = camera.cy - camera.fy * math.tan(self.pitch)
        """Image row of the horizon of the ``exact`` convention (no roll, so the same row in every ego view)."""
        self.rig = VistaRig(camera, resize) if convention == "vista" else None
        """VISTA's conventions for this camera (``vista`` only)."""
        self.object_K = self.rig.object_K if self.rig else self.K
        """Intrinsics objects are drawn with (full-frame pixel index coordinates)."""

    def homographies(self, relative: tuple[float, float, float]) -> tuple[np.ndarray, np.ndarray]:
        """(ground, sky) homographies taking ego-view pixels to recorded-frame pixels.

        Args:
            relative: ``(lateral, longitudinal, yaw)`` of the ego in the recorded pose's frame.
        """
        if self.rig is not None:
            return self.rig.homographies(relative)[:2]
        lat, lon, yaw = relative
        c, s = math.cos(yaw), math.sin(yaw)
        rot_car = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        R = self.P @ rot_car @ self.P.T
        t = self.P @ np.array([lon, -lat, 0.0])
        sky = self.K_src @ R @ self.K_inv
        ground = self.K_src @ (R + np.outer(t, self.normal) / self.height_m) @ self.K_inv
        return ground, sky

    def ground_line(self, relative: tuple[float, float, float]) -> np.ndarray:
        """The line ``l`` (3,) in full-frame ego pixels with ``l . p <= 0`` exactly on the ground (``vista``).

        For ``exact`` the boundary is the horizon row whatever the offset: ``(0, -1, horizon_row)``.
        """
        if self.rig is None:
            return np.array([0.0, -1.0, self.horizon_row])
        return self.rig.homographies(relative)[2]

    def _camera_from_car(self, yaw_offset: float) -> np.ndarray:
        """3x3: car axes (forward, left, up) to the axes objects are projected from (OpenCV camera axes)."""
        return self.P if self.rig is None else self.rig.camera_from_car(yaw_offset)

    def world_to_camera(self, pose: tuple[float, float, float], points: np.ndarray, yaw_offset: float = 0.0) -> np.ndarray:
        """World points (n, 3) (x, y, z up) to camera axes of the car at ``pose`` (n, 3).

        ``yaw_offset`` is the ego's yaw relative to the recorded pose; only ``vista`` depends on it.
        """
        x, y, h = pose
        c, s = math.cos(h), math.sin(h)
        dx, dy = points[:, 0] - x, points[:, 1] - y
        car = np.stack([c * dx + s * dy, -s * dx + c * dy, points[:, 2] - self.height_m], axis=1)
        return car @ self._camera_from_car(yaw_offset).T

    def world_projection(self, pose: tuple[float, float, float], region: Region | None = None,
                         yaw_offset: float = 0.0) -> np.ndarray:
        """3x4 matrix taking homogeneous world points to homogeneous pixels of ``region`` (default: full frame).

        The third output coordinate is the camera depth (z), since the last rows of K and of the region map
        are (0, 0, 1). ``yaw_offset``: as in :meth:`world_to_camera`. With ``vista`` the points land where
        VISTA's object renderer puts them (its camera node and centred principal point).
        """
        x, y, h = pose
        c, s = math.cos(h), math.sin(h)
        car_from_world = np.array([[c, s, 0.0, -c * x - s * y], [-s, c, 0.0, s * x - c * y],
                                   [0.0, 0.0, 1.0, -self.height_m]])
        M = self.object_K @ self._camera_from_car(yaw_offset) @ car_from_world
        if region is None:
            return M
        sc = region.scale
        region_from_full = np.array([[1.0 / sc, 0.0, (0.5 - region.x0) / sc - 0.5],
                                     [0.0, 1.0 / sc, (0.5 - region.y0) / sc - 0.5], [0.0, 0.0, 1.0]])
        return region_from_full @ M

    def project(self, cam: np.ndarray) -> np.ndarray:
        """Camera-axis points (n, 3) with z > 0 to full-frame pixel coordinates (n, 2)."""
        uvw = cam @ self.object_K.T
        return uvw[:, :2] / uvw[:, 2:3]


def _warp_rows(source: np.ndarray, H: np.ndarray, region: Region, r0: int, r1: int, dst: np.ndarray) -> None:
    """Write region rows ``r0:r1`` of the view through homography ``H`` (ego full frame to source) into ``dst``."""
    import cv2

    if r1 <= r0:
        return
    shift = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, r0], [0.0, 0.0, 1.0]])
    cv2.warpPerspective(source, H @ region.to_full @ shift, (region.width, r1 - r0), dst=dst,
                        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))


def _rows_where(a: float, b: float, n: int) -> tuple[int, int]:
    """The run ``(start, stop)`` of rows ``r`` in ``range(n)`` with ``a r + b <= 0``."""
    if a == 0.0:
        return (0, n) if b <= 0.0 else (0, 0)
    edge = -b / a
    if a > 0.0:
        return 0, min(max(math.floor(edge) + 1, 0), n)
    return min(max(math.ceil(edge), 0), n), n


def _synthesize_exact(model: CameraModel, source: np.ndarray, relative: tuple[float, float, float], region: Region,
                      out: np.ndarray) -> None:
    """Rows above the horizon through the sky homography, the rest through the ground homography."""
    ground, sky = model.homographies(relative)
    # First region row whose pixel centre lies strictly below the horizon.
    first_ground = (model.horizon_row - region.y0 + 0.5) / region.scale - 0.5
    split = min(max(math.floor(first_ground) + 1, 0), region.height)
    _warp_rows(source, sky, region, 0, split, out[:split])
    _warp_rows(source, ground, region, split, region.height, out[split:])


_MARGIN = 1e-6
"""Slack (in line units) that sends rows within rounding of the ground line to the per-pixel band."""


def _synthesize_vista(model: CameraModel, source: np.ndarray, relative: tuple[float, float, float], region: Region,
                      out: np.ndarray) -> None:
    """The ``vista`` view. VISTA samples frames resized (area-averaged) to the synthesis size; for frames
    recorded larger, the region is warped at the recorded pixel density and area-averaged down to its size,
    which matches that without resizing the whole frame."""
    import cv2

    factor = model.resize[0, 0]
    if factor <= 1.0 + 1e-9:
        _vista_rows(model, source, relative, region, out)
        return
    width, height = round(region.width * factor), round(region.height * factor)
    fine = Region(region.x0, region.y0, width, height, region.scale * region.width / width)
    dense = np.empty((height, width, 3), np.uint8)
    _vista_rows(model, source, relative, fine, dense)
    cv2.resize(dense, (region.width, region.height), dst=out, interpolation=cv2.INTER_AREA)


def _vista_rows(model: CameraModel, source: np.ndarray, relative: tuple[float, float, float], region: Region,
                out: np.ndarray) -> None:
    """Rows wholly on one side of the sloping ground line through one homography; the band of rows the line
    crosses through both, joined by the line's half-plane (exact per pixel centre)."""
    ground, sky, line = model.rig.homographies(relative)
    l0, l1, l2 = line @ region.to_full  # in region pixels
    across = l0 * (region.width - 1)  # the line's change from the first to the last column
    # Rows whose every pixel is on the ground (worst column <= 0), and rows with none (best column > 0); both
    # are runs at the two ends, since the first and last columns' values share the slope l1.
    g0, g1 = _rows_where(l1, l2 + max(across, 0.0) + _MARGIN, region.height)
    s0, s1 = _rows_where(-l1, -(l2 + min(across, 0.0)) + _MARGIN, region.height)
    n0, n1 = (0, g0) if g0 > 0 else (g1, region.height)  # the rest, also one run
    _warp_rows(source, sky, region, n0, n1, out[n0:n1])
    _warp_rows(source, ground, region, g0, g1, out[g0:g1])
    # The band: rows neither wholly ground nor wholly sky; the sky run sits at one end of the rest.
    b0, b1 = (n0, n1) if s1 <= s0 else (s1, n1) if s0 <= n0 else (n0, s0)
    if b1 > b0:
        lower = np.empty((b1 - b0, region.width, 3), np.uint8)
        _warp_rows(source, ground, region, b0, b1, lower)
        on_ground = (l0 * np.arange(region.width))[None, :] + (l1 * np.arange(b0, b1) + l2)[:, None] <= 0.0
        np.copyto(out[b0:b1], lower, where=on_ground[..., None])


def synthesize(model: CameraModel, source: np.ndarray, relative: tuple[float, float, float], region: Region,
               out: np.ndarray | None = None) -> np.ndarray:
    """The ego view of ``region`` synthesized from the recorded ``source`` frame (uint8 HxWx3).

    Pixels on the ground use the ground homography, the rest the sky (far-plane) homography; both are
    bilinear (``INTER_LINEAR``) with black outside the recorded frame. The convention is ``model``'s.
    """
    if out is None:
        out = np.empty((region.height, region.width, 3), dtype=np.uint8)
    if model.rig is None:
        _synthesize_exact(model, source, relative, region, out)
    else:
        _synthesize_vista(model, source, relative, region, out)
    return out
