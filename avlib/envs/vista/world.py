"""The 3-D road world behind a synthetic trace, saved beside it as ``avlib_world.json`` (VISTA ignores it).

The simulator itself never reads this file: it knows only the recorded trace. The world is the ground
truth that the recorder drove through, kept so that the *true* view at any ego pose can be rendered and
compared with the synthesized one (``avlib bench fidelity``).

Example:
    >>> trace = Trace.load("data/traces/synthetic/road1_dusk_glare")
    >>> world = RoadWorld.load(trace.path)
    >>> true_view = world.render_view(world.human_poses[100] + [0, 0, 0.05], trace.camera)  # 0.05 rad to the left
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from avlib.envs.vista import lighting as lighting_mod
from avlib.envs.vista.camera import CameraParams
from avlib.envs.vista.ground import GroundPainter
from avlib.envs.vista.roads import LANE_WIDTH, VERGE_WIDTH, RoadPolyline
from avlib.envs.vista.scene import FAR, GRASS_TILE_M, NEAR, ROAD_TEX_PERIOD, Scene, grass_texture
from avlib.io import write_text

WORLD_FILE = "avlib_world.json"
FORMAT = "avlib-world/1"


def markings() -> list[dict]:
    """The painted lines, as offsets from the canonical road centre line (positive = left of its direction).

    Dashed lines repeat every ``period_m`` along the canonical arc length and are painted where
    ``(s mod period_m)`` falls in one of the ``dashes_m`` intervals.
    """
    edge = LANE_WIDTH - 0.15
    return [{"name": "centre", "offset_m": 0.0, "width_m": 0.15, "period_m": ROAD_TEX_PERIOD,
             "dashes_m": [[0.0, 3.0], [9.0, 12.0]]},
            {"name": "left_edge", "offset_m": edge, "width_m": 0.15, "period_m": None, "dashes_m": None},
            {"name": "right_edge", "offset_m": -edge, "width_m": 0.15, "period_m": None, "dashes_m": None}]


class RoadWorld:
    """A road (canonical centre line + roadside objects), its lighting, and the human drive recorded in it.

    Attributes:
        road: "1", "2" or "straight".
        reverse: the drive runs against the canonical direction of the road.
        centerline: road centre line oriented along the drive (arc length grows as the car advances).
        lane: centre line of the driven lane (``lane_offset_m`` from ``centerline``, negative = right).
        human_poses: (n, 3) camera poses per frame, (x, y, heading), world frame, heading CCW from +x.
        frame_times: (n,) the trace's frame times in s.
    """

    def __init__(self, road: str, reverse: bool, road_points: np.ndarray, objects: list[dict],
                 light: lighting_mod.Lighting, sun_azimuth: float, human_poses: np.ndarray, frame_times: np.ndarray,
                 lane_offset_m: float = -LANE_WIDTH / 2, recording: dict | None = None) -> None:
        self.road, self.reverse = str(road), bool(reverse)
        self.road_line = RoadPolyline(road_points)
        self.centerline = self.road_line.reversed() if self.reverse else self.road_line
        self.lane_offset_m = float(lane_offset_m)
        self.lane = self.centerline.offset(self.lane_offset_m)
        self.objects = objects
        self.lighting = light
        self.sun_azimuth = float(sun_azimuth)
        self.human_poses = np.asarray(human_poses, np.float64).reshape(-1, 3)
        self.frame_times = np.asarray(frame_times, np.float64)
        self.recording = dict(recording or {})
        self._scene = None
        self._atmospheres: dict[tuple, lighting_mod.Atmosphere] = {}

    @property
    def sun(self) -> np.ndarray:
        """Unit vector towards the sun, world frame (z up)."""
        return lighting_mod.sun_vector(self.lighting, self.sun_azimuth)

    def to_dict(self) -> dict:
        """Plain data (floats kept exactly, so a loaded world renders the recorded frames bit for bit)."""
        return {"format": FORMAT, "road": self.road, "reverse": self.reverse, "lane_width_m": LANE_WIDTH,
                "verge_width_m": VERGE_WIDTH, "lanes": 2, "lane_offset_m": self.lane_offset_m,
                "markings": markings(), "recording": self.recording,
                "lighting": self.lighting.to_dict(), "sun_azimuth_rad": self.sun_azimuth,
                "road_points": self.road_line.points.tolist(), "objects": self.objects,
                "frame_times": self.frame_times.tolist(), "human_poses": self.human_poses.tolist()}

    def save(self, trace_dir: str | Path) -> Path:
        """Write ``<trace_dir>/avlib_world.json`` atomically."""

        path = Path(trace_dir) / WORLD_FILE
        write_text(path, json.dumps(self.to_dict()) + "\n")
        return path

    @classmethod
    def load(cls, trace_dir: str | Path) -> RoadWorld:
        """Read the world stored beside a synthetic trace.

        Raises:
            FileNotFoundError: the trace has no world file (a real trace, for instance).
            ValueError: the file is not an avlib world description.
        """
        path = Path(trace_dir) / WORLD_FILE
        if not path.is_file():
            raise FileNotFoundError(f"{path}: missing; only traces recorded by `avlib traces synth` have a 3-D world")
        try:
            d = json.loads(path.read_text())
            if d.get("format") != FORMAT:
                raise ValueError(f"format {d.get('format')!r}, expected {FORMAT!r}")
            return cls(d["road"], d["reverse"], np.asarray(d["road_points"]), d["objects"],
                       lighting_mod.from_dict(d["lighting"]), d["sun_azimuth_rad"], np.asarray(d["human_poses"]),
                       np.asarray(d["frame_times"]), d["lane_offset_m"], d.get("recording"))
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: not a valid avlib world description ({exc})") from None

    def render_view(self, pose_xyh: np.ndarray, camera: CameraParams, size: tuple[int, int] | None = None) -> np.ndarray:
        """The true camera view at ego pose ``pose_xyh`` = (x, y, heading): (h, w, 3) uint8 RGB.

        Same renderer and lighting as the recording; ``size`` (h, w) defaults to the camera's own.
        """
        cam = camera if size is None or tuple(size) == (camera.height, camera.width) else camera.resized(*size)
        scene = self._get_scene()
        atmosphere = self._atmosphere(cam)
        light = self.lighting
        rgb, depth, sky = scene.render(np.asarray(pose_xyh, np.float64), cam.K, (cam.height, cam.width), cam.height_m,
                                       cam.pitch, self.sun * 100.0, light.light_color, light.ambient, light.diffuse)
        yaw = float(pose_xyh[2])
        sx, sy, sz = self.sun
        sun_cam = np.array([math.cos(yaw) * sx + math.sin(yaw) * sy, -math.sin(yaw) * sx + math.cos(yaw) * sy, sz])
        return atmosphere.composite(rgb, depth, sky, sun_cam, np.asarray(pose_xyh, np.float64))

    def _get_scene(self):
        if self._scene is None:
            self._scene = Scene(self.road_line, self.objects)
        return self._scene

    def _atmosphere(self, cam: CameraParams) -> lighting_mod.Atmosphere:
        key = (cam.height, cam.width, *cam.K.reshape(-1).tolist(), cam.pitch, cam.height_m)
        if key not in self._atmospheres:
            light = self.lighting
            # TinyRenderer's shading of a level surface under the sun: ambient + diffuse * max(0, n.l) * colour.
            shade = light.ambient + light.diffuse * max(0.0, float(self.sun[2])) * np.asarray(light.light_color)

            def ground(rays: np.ndarray) -> GroundPainter:
                return GroundPainter(rays, cam.height_m, grass_texture(), GRASS_TILE_M, shade, light.haze_color,
                                     light.haze_distance)

            self._atmospheres[key] = lighting_mod.Atmosphere(light, cam.K, (cam.height, cam.width), cam.pitch,
                                                             NEAR, FAR, ground=ground)
        return self._atmospheres[key]

    def close(self) -> None:
        """Release the renderer (the world stays usable; the next render rebuilds it)."""
        if self._scene is not None:
            self._scene.close()
            self._scene = None

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 - interpreter shutdown: pybullet may already be gone
            pass
