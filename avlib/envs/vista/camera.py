"""Camera calibration of a trace: VISTA's ``params.xml`` read, written and resized.

The rig frame is VISTA's (OpenGL): x right, y up, z back. The quaternion is (x, y, z, w); VISTA derives the
ground plane from it (``normal = R(q) applied to +y`` in its own convention), and the z component of that
normal is the sine of the camera's downward pitch. The RIG of the MIT car, ``quaternion 0,0,-0.0436194,0.9990482``,
is a camera looking 5 degrees down.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from avlib.io import write_text
from avlib.schema import quote

CAMERA_NAME = "camera_front"
"""VISTA's master sensor; the only camera avlib records."""

RIG = {"width": 960, "height": 600, "fx": 262.242074, "fy": 261.700119, "cx": 498.437823, "cy": 285.741420,
       "position": (0.0, 1.7653, 0.0), "quaternion": (0.0, 0.0, -0.0436194, 0.9990482), "roi": (270, 264, 405, 729)}
"""The calibration of VISTA's example rig (vista-6s191 ``RIG.xml``), at its native 600x960."""

SIDE_PX = (16, 16384)
"""Allowed image width and height in pixels."""
FOCAL_PER_SIDE = (0.05, 100.0)
"""Allowed ``fx / width`` and ``fy / height``: a field of view between about 0.6 and 169 degrees (the RIG: 0.27, 0.44)."""
HEIGHT_M = (0.1, 20.0)
"""Allowed camera height above the road in metres (``position[1]``; the RIG: 1.7653)."""
POSITION_M = 100.0
"""Largest allowed |component| of ``position`` in metres."""


class CameraParamsError(ValueError):
    """``params.xml`` is missing a key or holds a value that cannot be parsed."""


@dataclass(frozen=True)
class CameraParams:
    """Pinhole calibration of the recording camera, as VISTA's ``params.xml`` stores it.

    Intrinsics (``fx, fy, cx, cy``) and ``roi`` (i1, j1, i2, j2: rows then columns) are in pixels at
    ``width x height``; :meth:`resized` rescales them the way VISTA's ``config['size']`` does.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    position: tuple[float, float, float] = (0.0, 1.7653, 0.0)
    quaternion: tuple[float, float, float, float] = (0.0, 0.0, -0.0436194, 0.9990482)
    roi: tuple[int, int, int, int] = (0, 0, 0, 0)
    roi_angle: float = 0.0
    """ROI rotation in degrees, as stored in the file."""
    distortion: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))
    name: str = CAMERA_NAME

    @classmethod
    def rig(cls, height: int = 600, width: int = 960) -> CameraParams:
        """VISTA's example rig calibration, resized to ``height x width``."""
        base = cls(width=RIG["width"], height=RIG["height"], fx=RIG["fx"], fy=RIG["fy"], cx=RIG["cx"], cy=RIG["cy"],
                   position=RIG["position"], quaternion=RIG["quaternion"], roi=RIG["roi"])
        return base.resized(height, width)

    def resized(self, height: int, width: int) -> CameraParams:
        """The same camera producing ``height x width`` images (VISTA's ``CameraParams.resize``)."""
        sy, sx = height / self.height, width / self.width
        # VISTA truncates with int(); the epsilon keeps 270 * (400 / 600) = 179.99999... at 180.
        i1, j1, i2, j2 = self.roi
        roi = tuple(int(v * s + 1e-9) for v, s in ((i1, sy), (j1, sx), (i2, sy), (j2, sx)))
        return replace(self, width=int(width), height=int(height), fx=self.fx * sx, fy=self.fy * sy,
                       cx=self.cx * sx, cy=self.cy * sy, roi=roi)

    @property
    def K(self) -> np.ndarray:
        """The 3x3 intrinsic matrix (pixels at ``width x height``)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def height_m(self) -> float:
        """Camera height above the ground in metres (the rig's y position)."""
        return float(self.position[1])

    @property
    def ground_normal(self) -> np.ndarray:
        """World up in camera axes (x right, y up, z back), as VISTA derives the ground plane normal."""
        x, y, z, w = self.quaternion
        return np.array([2.0 * (y * z + w * y), 1.0 - 2.0 * (x * x + z * z), 2.0 * (x * y - z * w)])

    @property
    def pitch(self) -> float:
        """Downward pitch of the optical axis in radians (positive = looking down)."""
        n = self.ground_normal
        return float(math.asin(max(-1.0, min(1.0, n[2] / np.linalg.norm(n)))))

    def to_xml(self) -> str:
        """The calibration as a VISTA ``params.xml`` document (vectors comma-separated)."""
        vec = ",".join
        props = {
            "width": str(self.width), "height": str(self.height),
            "fx": repr(float(self.fx)), "fy": repr(float(self.fy)), "cx": repr(float(self.cx)), "cy": repr(float(self.cy)),
            "distortion": vec(repr(float(v)) for v in self.distortion),
            "quaternion": vec(repr(float(v)) for v in self.quaternion),
            "position": vec(repr(float(v)) for v in self.position),
            "roi": vec(str(int(v)) for v in self.roi), "roi_angle": repr(float(self.roi_angle)),
        }
        lines = ['<?xml version="1.0" encoding="utf-8"?>', "<rig>", "  <sensors>", f'    <camera name="{self.name}">']
        lines += [f'      <property name="{k}" value="{v}"/>' for k, v in props.items()]
        lines += ["    </camera>", "  </sensors>", "</rig>", ""]
        return "\n".join(lines)

    def save(self, path: str | Path) -> None:
        """Write ``params.xml`` atomically."""
        write_text(path, self.to_xml())

    @classmethod
    def load(cls, path: str | Path, name: str = CAMERA_NAME) -> CameraParams:
        """Read camera ``name`` from a VISTA ``params.xml``.

        Raises:
            CameraParamsError: the file does not parse, lacks the camera or a key, or holds a bad value.
        """
        path = Path(path)
        try:
            # VISTA lower-cases the whole document before parsing; so do we, so mixed-case files read the same.
            root = ET.fromstring(path.read_bytes().lower())
        except (OSError, ET.ParseError) as exc:
            raise CameraParamsError(f"{path}: not readable XML ({exc})") from None
        cameras = {c.get("name"): c for c in root.findall("sensors/camera")}
        if name not in cameras:
            raise CameraParamsError(f"{path}: no <sensors><camera name=\"{name}\"> (found {sorted(map(str, cameras))})")
        props = {p.get("name"): p.get("value") for p in cameras[name].findall("property")}
        return cls._from_props(props, path, name)

    @classmethod
    def _from_props(cls, props: dict[str, str | None], path: Path, name: str) -> CameraParams:
        def number(key: str, kind: type = float) -> float:
            return _vector(props, key, path, 1, kind)[0]

        return cls(width=int(number("width", int)), height=int(number("height", int)),
                   fx=number("fx"), fy=number("fy"), cx=number("cx"), cy=number("cy"),
                   position=tuple(_vector(props, "position", path, 3)),
                   quaternion=tuple(_vector(props, "quaternion", path, 4)),
                   roi=tuple(int(v) for v in _vector(props, "roi", path, 4, int)),
                   roi_angle=number("roi_angle") if "roi_angle" in props else 0.0,
                   distortion=tuple(_vector(props, "distortion", path, None)) if "distortion" in props else (0.0,) * 5,
                   name=name)

    def validate(self, source: str = "params.xml") -> None:
        """Raise :class:`CameraParamsError` if the calibration cannot describe a real camera.

        Bounds: :data:`SIDE_PX`, :data:`FOCAL_PER_SIDE`, the principal point inside the image, :data:`HEIGHT_M`,
        :data:`POSITION_M`, a unit quaternion, finite distortion and the ROI inside the image.
        """
        problems = [p for p in (self._size_problem(), self._intrinsics_problem(), self._pose_problem()) if p]
        i1, j1, i2, j2 = self.roi
        if not (0 <= i1 < i2 <= self.height and 0 <= j1 < j2 <= self.width):
            problems.append(f"roi {self.roi} is not inside the {self.height}x{self.width} image")
        if problems:
            raise CameraParamsError(f"{source}: " + "; ".join(problems) + "; fix the calibration")

    def _size_problem(self) -> str | None:
        lo, hi = SIDE_PX
        if not (lo <= self.width <= hi and lo <= self.height <= hi):
            return f"size {self.height}x{self.width} is outside {lo}..{hi} pixels a side"
        return None

    def _intrinsics_problem(self) -> str | None:
        lo, hi = FOCAL_PER_SIDE
        if not all(math.isfinite(v) for v in (self.fx, self.fy, self.cx, self.cy)):
            return f"fx, fy, cx, cy ({self.fx}, {self.fy}, {self.cx}, {self.cy}) must be finite"
        if not (lo <= self.fx / self.width <= hi and lo <= self.fy / self.height <= hi):
            return (f"focal lengths fx={self.fx:.6g}, fy={self.fy:.6g} must lie within {lo}..{hi} times the width "
                    f"and height ({self.width}x{self.height} pixels)")
        if not (0 <= self.cx <= self.width and 0 <= self.cy <= self.height):
            return f"principal point cx={self.cx:.6g}, cy={self.cy:.6g} is not inside the {self.width}x{self.height} image"
        return None

    def _pose_problem(self) -> str | None:
        if not all(math.isfinite(v) for v in (*self.position, *self.quaternion, *self.distortion)):
            return "position, quaternion and distortion must be finite"
        if max(abs(v) for v in self.position) > POSITION_M or not HEIGHT_M[0] <= self.position[1] <= HEIGHT_M[1]:
            return (f"position {self.position} must be within {POSITION_M:g} m, with a height (2nd value) of "
                    f"{HEIGHT_M[0]}..{HEIGHT_M[1]} m")
        if not 0.5 < float(np.linalg.norm(self.quaternion)) < 1.5:
            return f"quaternion {self.quaternion} is not a unit quaternion"
        return None


def _vector(props: dict[str, str | None], key: str, path: Path, n: int | None, kind: type = float) -> list:
    if props.get(key) is None:
        raise CameraParamsError(f"{path}: camera property {key!r} is missing")
    text = str(props[key]).strip()
    if n != 1 and "," not in text and len(text.split()) > 1:
        raise CameraParamsError(f"{path}: {key}={quote(text)} must be comma-separated (VISTA cannot read spaces)")
    try:
        values = [_number(v, kind) for v in text.split(",")]
    except ValueError as exc:
        raise CameraParamsError(f"{path}: {key}={quote(text)}: each value must be {exc}") from None
    if n is not None and len(values) != n:
        raise CameraParamsError(f"{path}: {key}={quote(text)} has {len(values)} values, expected {n}")
    return values


def _number(text: str, kind: type) -> float | int:
    """One value of a property: a finite float, or for ``int`` an integral one (``"1e400"`` is refused)."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError("a number") from None
    if not math.isfinite(value):
        raise ValueError("a finite number")
    if kind is int:
        if value != int(value) or abs(value) > 1e9:
            raise ValueError("an integer")
        return int(value)
    return value
