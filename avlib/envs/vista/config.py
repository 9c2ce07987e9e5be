"""Parameters of the VISTA-style task and of the recorded traces (``params.yaml: envs.vista``, ``traces``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from avlib.schema import ParamsError, bounded


@dataclass
class VistaEnvConfig:
    """The paper's VISTA task: lane following with a static obstacle car (paper eq. 3-5)."""

    id: Literal["avlib/VistaLaneObstacle-v0", "avlib/VistaLane-v0"] = "avlib/VistaLaneObstacle-v0"
    """Gymnasium id of the environment the VISTA experiments train on."""
    road_width: float = bounded(4.0, 1.0, 20.0, doc="road width in m; Z_lat of eq. 4 is half of it")
    obstacle_distance_m: tuple[float, float] = bounded((50.0, 60.0), 1.0, 500.0, doc="obstacle distance ahead, U[a, b] m")
    obstacle_lateral_m: tuple[float, float] = bounded((-3.0, 3.0), -10.0, 10.0, doc="obstacle lateral noise, U[a, b] m")
    collision_buffer_m: float = bounded(5.0, 0.0, 50.0, doc="ego polygon dilation of eq. 5, in m")
    collision_scale: float = bounded(10.0, 0.0, 1000.0, doc="factor on the overlap fraction of eq. 5")
    max_rotation_deg: float = bounded(130.0, 0.0, 180.0, lo_open=True, doc="steering-angle limit that ends an episode")
    max_episode_steps: int = bounded(1000, 1, 1_000_000, doc="time limit (reported as truncated)")


@dataclass
class TraceRecording:
    """One synthetic drive recorded by the trace-prep stage."""

    name: str
    """Folder name under ``data/traces/``."""
    road: int = bounded(1, 1, 2, doc="which of the two roads")
    reverse: bool = False
    """Drive the road in the opposite direction."""
    lighting: Literal["dusk_glare", "noon", "overcast", "morning"] = "noon"
    """Lighting preset (``avlib.envs.vista.lighting.PRESETS``); ``dusk_glare`` drives into a low sun."""
    seed: int = bounded(0, 0, 2**31 - 1, doc="seed of the human driver's noise")


@dataclass
class TracesConfig:
    """The trace-prep stage: the paper's 4 traces (2 roads x forward/reverse), one with low sun glare."""

    size: tuple[int, int] = bounded((400, 640), 16, 4096, doc="recorded frame size, height x width")
    hard_trace: str = "road1_dusk_glare"
    """The paper's hard 5:46 PM trace, on which every VISTA experiment trains."""
    recordings: list[TraceRecording] = field(default_factory=lambda: [
        TraceRecording("road1_dusk_glare", road=1, reverse=False, lighting="dusk_glare", seed=1),
        TraceRecording("road1_reverse_noon", road=1, reverse=True, lighting="noon", seed=2),
        TraceRecording("road2_overcast", road=2, reverse=False, lighting="overcast", seed=3),
        TraceRecording("road2_reverse_morning", road=2, reverse=True, lighting="morning", seed=4),
    ])
    """The drives to record."""

    def __post_init__(self) -> None:
        names = [r.name for r in self.recordings]
        if len(set(names)) != len(names):
            raise ParamsError(f"recordings: names {names} must be unique (each is a folder under data/traces)")
        if not self.recordings:
            raise ParamsError("recordings: [] must list at least one drive")
