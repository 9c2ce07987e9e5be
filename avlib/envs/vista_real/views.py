"""Novel views straight from VISTA's renderer, and a per-pixel model of what that renderer computes.

:class:`VistaViews` drives VISTA 2.0.6's own ``ViewSynthesis`` (pyrender over EGL) on a given frame, so a
fidelity check compares synthesizers on the very same input pixels. :func:`vista_homography_view` reproduces
VISTA's FIXED_PLANE result *including VISTA's conventions* by casting every pixel's ray at the two planes of
VISTA's scene; those conventions (:class:`avlib.envs.vista.synthesis.VistaRig`) differ from the pinhole
geometry of the calibration (avlib's ``exact`` synthesis):

- the principal point is taken as the image centre (``cx, cy = w/2, h/2``), not the calibrated one;
- the mesh depth of the main camera is divided by 1.1, so parallax is that of a ground plane 1.1x nearer;
- the mesh node and the camera node are posed with the rig quaternion as a scene rotation (for the RIG
  value, a roll about the optical axis), while the ground plane is derived from the same quaternion as a
  pitch; the ego's translation is therefore rotated by that roll relative to the ground;
- mesh vertices sit on integer pixel coordinates while OpenGL samples pixel centres, and the colours are
  mirrored by one column: the zero-offset view is the input shifted by half a pixel right and up.
- the pitch lives only in the ground plane (the camera node is never pitched), so a yaw offset turns the
  camera about its own, pitched, y axis rather than about the vertical.

avlib's ``vista`` synthesis convention computes the same thing as two plane homographies and a boundary line
(:func:`avlib.envs.vista.synthesis.synthesize`); this per-pixel ray cast is the independent reference it is
tested against, and agreement between it and VISTA's rendering shows which conventions explain a difference.
"""

from __future__ import annotations

import numpy as np

from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.synthesis import FAR_DEPTH, MAIN_DEPTH_DIVISOR, VistaRig, VistaScene
from avlib.envs.vista_real.compat import import_vista, release_renderer

__all__ = ["FAR_DEPTH", "MAIN_DEPTH_DIVISOR", "VistaViews", "vista_homography_view"]


class VistaViews:
    """VISTA's ``ViewSynthesis`` for one trace camera at ``size``; :meth:`render` takes RGB, returns RGB."""

    def __init__(self, params_xml: str, size: tuple[int, int]) -> None:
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

        release_renderer(self.synth._renderer)


def _nearest_hit(scene: VistaScene, rays: np.ndarray) -> np.ndarray:
    """The point (3, n) where each ray (3, n) from the scene's origin first meets the ground or the far plane."""
    o = scene.origin
    best, point = np.full(rays.shape[1], np.inf), np.zeros_like(rays)
    for n, c in (scene.ground, scene.far):  # ground first: it wins ties
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (c - n @ o) / (n @ rays)
        s = np.where(s > 0, s, np.inf)
        nearer = s < best
        point[:, nearer] = o[:, None] + s[nearer] * rays[:, nearer]
        best = np.where(nearer, s, best)
    return point


def vista_homography_view(camera: CameraParams, source_rgb: np.ndarray, relative: tuple[float, float, float],
                          rows: slice, cols: slice) -> np.ndarray:
    """VISTA's FIXED_PLANE view (RGB) of the window ``rows x cols`` of a ``camera``-sized frame, ray by ray.

    Every pixel's ray is intersected with both planes of VISTA's scene; the nearer hit is projected into the
    recorded frame (``cv2.remap``, bilinear, black outside).
    """
    import cv2

    scene = VistaRig(camera).scene(relative)
    jj, ii = np.meshgrid(np.arange(cols.start, cols.stop, dtype=float), np.arange(rows.start, rows.stop, dtype=float))
    pixels = np.stack([jj.ravel(), ii.ravel(), np.ones(jj.size)])
    src = scene.pixel_from_point @ _nearest_hit(scene, scene.ray_from_pixel @ pixels)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (src[:2] / src[2]).astype(np.float32)
    shape = jj.shape
    return cv2.remap(source_rgb, uv[0].reshape(shape), uv[1].reshape(shape), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
