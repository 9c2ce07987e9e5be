"""Novel views straight from VISTA's renderer, and a closed-form model of what that renderer computes.

:class:`VistaViews` drives VISTA 2.0.6's own ``ViewSynthesis`` (pyrender over EGL) on a given frame, so a
fidelity check compares synthesizers on the very same input pixels. :func:`vista_homography_view` reproduces
VISTA's FIXED_PLANE result with two homographies *including VISTA's conventions*, which differ from the
pinhole geometry of the calibration (and of avlib's synthesis):

- the principal point is taken as the image centre (``cx, cy = w/2, h/2``), not the calibrated one;
- the mesh depth of the main camera is divided by 1.1, so parallax is that of a ground plane 1.1x nearer;
- the mesh node and the camera node are posed with the rig quaternion as a scene rotation (for the RIG
  value, a roll about the optical axis), while the ground plane is derived from the same quaternion as a
  pitch; the ego's translation is therefore rotated by that roll relative to the ground;
- mesh vertices sit on integer pixel coordinates while OpenGL samples pixel centres, and the colours are
  mirrored by one column: the zero-offset view is the input shifted by half a pixel right and up.
- the pitch lives only in the ground plane (the camera node is never pitched), so a yaw offset turns the
  camera about its own, pitched, y axis rather than about the vertical.

Agreement between this model and VISTA's rendering shows which of those conventions explain a difference.
"""

from __future__ import annotations

import numpy as np

from avlib.envs.vista.camera import CameraParams

FAR_DEPTH = 10000.0 / 10.0
"""VISTA's depth for rays that miss the ground (``zfar / 10``)."""
MAIN_DEPTH_DIVISOR = 1.1
"""VISTA's ``k / 1.1`` "fronter order" hack for the main camera's mesh."""


class VistaViews:
    """VISTA's ``ViewSynthesis`` for one trace camera at ``size``; :meth:`render` takes RGB, returns RGB."""

    def __init__(self, params_xml: str, size: tuple[int, int]) -> None:
        from avlib.envs.vista_real.compat import import_vista

        import_vista()
        from vista.entities.sensors.camera_utils import CameraParams as VistaCameraParams
        from vista.entities.sensors.camera_utils import ViewSynthesis

        self.camera = VistaCameraParams(str(params_xml), "camera_front")
        self.camera.resize(*size)
        config = {"depth_mode": "FIXED_PLANE", "use_lighting": False, "directional_light_intensity": 10,
                  "recoloring_factor": 0.5}
        self.synth = ViewSynthesis(self.camera, config)

    def render(self, frame_rgb: np.ndarray, relative: tuple[float, float, float]) -> np.ndarray:
        """The full view at ``relative = (lateral, longitudinal, yaw)`` from the recorded pose (no objects)."""
        from vista.utils import transform

        trans, rot = transform.latlongyaw2vec(list(relative))
        bgr = np.ascontiguousarray(frame_rgb[..., ::-1])
        color, _ = self.synth.synthesize(np.array(trans, float), np.array(rot, float), {"camera_front": bgr})
        return np.ascontiguousarray(color[..., ::-1]).astype(np.uint8)

    def close(self) -> None:
        """Free the offscreen OpenGL context."""
        from avlib.envs.vista_real.compat import release_renderer

        release_renderer(self.synth._renderer)


def _euler_xyz(matrix_or_quat: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(matrix_or_quat).as_euler("xyz")


def _plane_maps(H_pix: np.ndarray, G: np.ndarray, plane_n: np.ndarray, plane_c: np.ndarray, origin: np.ndarray,
                rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray-plane distance (inf when missed) and source pixel coordinates for rays (3, n) from ``origin``."""
    denom = plane_n @ rays
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (plane_c - plane_n @ origin) / denom
    s = np.where(s > 0, s, np.inf)
    src = H_pix @ (G @ rays)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = src[:2] / src[2]
    return s, uv


def vista_homography_view(camera: CameraParams, source_rgb: np.ndarray, relative: tuple[float, float, float],
                          rows: slice, cols: slice) -> np.ndarray:
    """VISTA's FIXED_PLANE view (RGB) of the window ``rows x cols`` of a ``camera``-sized frame, in closed form."""
    import cv2
    from scipy.spatial.transform import Rotation

    h, w = camera.height, camera.width
    fx, fy = camera.fx, camera.fy
    Kc = np.array([[fx, 0.0, w / 2.0], [0.0, fy, h / 2.0], [0.0, 0.0, 1.0]])
    q = np.asarray(camera.quaternion, float)
    R_q = Rotation.from_quat(q).as_matrix()
    lat, lon, yaw = relative
    R_cam = Rotation.from_euler("xyz", np.array([0.0, yaw, 0.0]) + _euler_xyz(q)).as_matrix()
    R_local = R_q.T @ R_cam  # camera axes -> mesh-local axes (the node translations cancel but for the ego's)
    origin = R_q.T @ np.array([lat, 0.0, -lon])
    n = camera.ground_normal
    d = float(np.asarray(camera.position) @ n)
    jj, ii = np.meshgrid(np.arange(cols.start, cols.stop) + 0.5, np.arange(rows.start, rows.stop) + 0.5)
    # OpenGL camera: looks down -z, y up; pixel rows grow downward.
    rays_cam = np.stack([(jj.ravel() - w / 2.0) / fx, -(ii.ravel() - h / 2.0) / fy, -np.ones(jj.size)])
    rays = R_local @ rays_cam
    # Mesh-local point X -> vertex pixel (u, v) = K (X / X_z); the colour there is source column w-1-u, row v.
    mirror = np.array([[-1.0, 0.0, w - 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    H_pix = mirror @ Kc
    out_maps = []
    for plane_n, plane_c in ((n, -d / MAIN_DEPTH_DIVISOR), (np.array([0.0, 0.0, 1.0]), -FAR_DEPTH / MAIN_DEPTH_DIVISOR)):
        G = np.outer(origin, plane_n) + (plane_c - plane_n @ origin) * np.eye(3)
        out_maps.append(_plane_maps(H_pix, G, plane_n, plane_c, origin, rays))
    (s_g, uv_g), (s_s, uv_s) = out_maps
    uv = np.where(s_g <= s_s, uv_g, uv_s).astype(np.float32)
    shape = (rows.stop - rows.start, cols.stop - cols.start)
    return cv2.remap(source_rgb, uv[0].reshape(shape), uv[1].reshape(shape), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
