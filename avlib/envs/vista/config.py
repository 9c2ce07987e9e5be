"""Parameters of the VISTA-style task and of the recorded traces (``params.yaml: envs.vista``, ``traces``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, Literal

from avlib.schema import ParamsError, bounded, quote


@dataclass
class WellPosedReward:
    """The ``well_posed`` reward variant: eq. 3-5 with the two flaws of the paper's reading removed.

    With the paper's 5 m buffer x 10 the best possible pass costs -356 to -481 (an obstacle entirely off the
    road still ~-459), while a crash or leaving the lane ends the episode at 0: crashing is free and passing is
    punished. Here (1) only the part of the obstacle that stands on the road is penalized, (2) the proximity
    penalty is a mild shaping term (a 1 m buffer, factor 1: a pass at the crash threshold costs about -15), and
    (3) ending the episode by a failure (crash, out of lane, steering limit) costs ``failure_penalty`` once.
    """

    collision_buffer_m: float = bounded(1.0, 0.0, 50.0, doc="ego polygon dilation of the proximity penalty, in m")
    collision_scale: float = bounded(1.0, 0.0, 1000.0, doc="factor on the on-road overlap fraction")
    failure_penalty: float = bounded(100.0, 0.0, 1e6, doc="reward of the step that ends the episode by crash, "
                                     "out_of_lane or max_rotation, negated (100: the convergence bar)")


@dataclass
class VistaDriving:
    """What every VISTA-style task shares: the ego's steering, its limit, episode starts and view synthesis."""

    trace_driven: ClassVar[bool] = True
    """The task drives on recorded traces: its environment takes ``trace_paths`` and an ``obs`` kind."""

    max_rotation_deg: float = bounded(130.0, 0.0, 180.0, lo_open=True, doc="steering-angle limit that ends an episode")
    rotation_limit: Literal["steering_wheel", "heading"] = "steering_wheel"
    """What "the steering angle exceeds 130 degrees" limits: ``steering_wheel`` = the steering-wheel angle
    ``degrees(arctan(2.78 kappa)) x 14.7`` (``|kappa| > 0.0559`` 1/m); ``heading`` = VISTA's own bound of its
    lane-following task, the ego's heading relative to the recorded pose beyond ``max_heading_deg``."""
    max_heading_deg: float = bounded(18.0, 0.0, 180.0, lo_open=True, doc="heading limit of rotation_limit=heading "
                                     "(VISTA: pi/10 rad = 18 degrees)")
    action_box: Literal["controller", "steering_limit"] = "controller"
    """Curvature range of the action space: ``controller`` = what VISTA's controller realizes (+-0.3354 1/m, of
    which 83 % ends the episode at once under the steering-wheel limit); ``steering_limit`` = +-the curvature of
    the steering-wheel limit (0.0559 1/m at 130 degrees), so no action ends the episode by itself."""
    min_steps_ahead: int = bounded(150, 1, 100_000, doc="episode starts leave at least this many steps (1/30 s) of "
                                   "recorded road ahead (the convergence bar of 100 needs 100 steps)")
    max_episode_steps: int | None = bounded(1000, 1, 1_000_000, doc="time limit (reported as truncated); null: none, "
                                            "episodes end only by a terminal cause (authors' scripts: no step cap)")
    start_seed: int | None = bounded(None, 0, 2**31 - 1, doc="null: each episode's start (trace, segment, frame) is "
                                     "drawn from its reset seed; an integer: every episode, training and evaluation, "
                                     "starts where this seed's draw puts it, while the other car's placement still "
                                     "follows the episode's seed (authors' scripts: world.set_seed(47) before every "
                                     "reset, DRIVE-Sim 19f694e vista_nautilus/ppo/minimal_ppo_continuous.py)")
    synthesis: Literal["exact", "vista"] = "exact"
    """View-synthesis convention: ``exact`` = the pinhole geometry of the calibration (the physically true view);
    ``vista`` = what VISTA 2.0.6's renderer computes (its principal point, depth scale, quaternion and pixel
    conventions), so views match the simulator the paper used (see :mod:`avlib.envs.vista.synthesis`)."""


@dataclass
class VistaEnvConfig(VistaDriving):
    """The paper's VISTA task: lane following with a static obstacle car (paper eq. 3-5)."""

    id: str = "avlib/VistaLaneObstacle-v0"
    """Gymnasium id of the environment the VISTA experiments train on."""
    road_width: float = bounded(4.0, 1.0, 20.0, doc="road width in m; Z_lat of eq. 4 is half of it")
    obstacle_distance_m: tuple[float, float] = bounded((50.0, 60.0), 1.0, 500.0, doc="obstacle distance ahead, U[a, b] m")
    obstacle_lateral_m: tuple[float, float] = bounded((-3.0, 3.0), -10.0, 10.0, doc="obstacle lateral noise, U[a, b] m")
    collision_buffer_m: float = bounded(5.0, 0.0, 50.0, doc="ego polygon dilation of eq. 5, in m")
    collision_scale: float = bounded(10.0, 0.0, 1000.0, doc="factor on the overlap fraction of eq. 5")
    collision_denominator: Literal["car", "buffered"] = "car"
    """What eq. 5's overlap ``|Buffer(P_ego) ∩ P_obstacle|`` is divided by (``paper`` reward): ``car`` = the car's own
    box, ``|P_ego|`` (10 m², as eq. 5 is written); ``buffered`` = the buffered box, ``|Buffer(P_ego)|`` (about 158 m²
    for 5 x 2 m and 5 m), as the authors' scripts (``my_reward_fn``, ``poly.area`` of the buffered polygon: DRIVE-Sim
    19f694e ``vista_nautilus/helper.py``), so a pass beside the obstacle costs ~16x less."""
    reward_floor: float | None = bounded(None, -1e6, 1.0, doc="lowest reward of a non-terminal step (paper reward); "
                                         "null: none. Authors' scripts: 0.0 (DRIVE-Sim 2cff9ca, kept in 19f694e, "
                                         "vista_nautilus/helper.py my_reward_fn), so no step is negative")
    reward: Literal["paper", "well_posed"] = "paper"
    """``paper``: eq. 3-5 with the authors' 5 m buffer x 10 (for reproduction); ``well_posed``: see
    :class:`WellPosedReward`."""
    well_posed: WellPosedReward = field(default_factory=WellPosedReward)
    """Settings of the ``well_posed`` reward variant."""


@dataclass
class OvertakeReward:
    """The overtaking task's reward: every term, and why it is there.

    Per step (not terminal): eq. 4 to the centre of the lane the ego is in, ``1 - (d / (lane_width / 2))^2``,
    times ``lane_weight`` in its own lane and ``passing_lane_weight`` in the passing lane, plus
    ``progress_weight`` per metre gained on the lead car until the ego is ``pass_margin_m`` ahead. The step that
    ends the episode pays ``pass_bonus`` for a completed pass, ``-crash_penalty`` for a crash and
    ``-failure_penalty`` for leaving the road or the steering limit.

    Why: the ego keeps the trace speed, so it cannot wait behind the lead car; it passes or fails. A completed
    pass ends the episode (its step count is the time to pass), so time in the passing lane must not pay: with
    ``passing_lane_weight`` 0 lingering there earns at most the progress terms, which a pass earns too, plus the
    bonus. No failure is ever cheaper than driving on (the flaw of the paper's obstacle reward, see
    ``WellPosedReward``): a crash costs more than the lane reward it could save.
    """

    lane_weight: float = bounded(1.0, 0.0, 1e3, doc="weight of eq. 4 in the ego's own lane (per step, at most 1)")
    passing_lane_weight: float = bounded(0.0, 0.0, 1e3, doc="weight of eq. 4 in the passing lane (0: the passing "
                                         "lane is road, not a failure, but earns nothing)")
    progress_weight: float = bounded(1.0, 0.0, 1e3, doc="reward per metre gained on the lead car before the pass")
    pass_bonus: float = bounded(100.0, 0.0, 1e6, doc="reward of the step that completes the pass")
    crash_penalty: float = bounded(100.0, 0.0, 1e6, doc="reward of a crash into the lead car, negated")
    failure_penalty: float = bounded(100.0, 0.0, 1e6, doc="reward of leaving the road or the steering limit, negated")


@dataclass
class OvertakeConfig(VistaDriving):
    """Beyond the paper: overtake a slower lead car by its second (passing) lane, and come back (README)."""

    id: str = "avlib/VistaOvertake-v0"
    """Gymnasium id of the overtaking environment."""
    lane_width: float = bounded(4.0, 1.0, 20.0, doc="width of each of the two lanes in m (the recorded roads': 4)")
    lead_gap_m: tuple[float, float] = bounded((15.0, 25.0), 6.0, 200.0, doc="lead car ahead at the start, centre to "
                                              "centre along the route, U[a, b] m")
    lead_speed_fraction: tuple[float, float] = bounded((0.4, 0.7), 0.0, 1.0, doc="lead speed / trace speed, U[a, b] "
                                                       "per episode")
    lead_speed_noise: float = bounded(0.03, 0.0, 0.5, doc="standard deviation of the lead's relative speed noise "
                                      "(Ornstein-Uhlenbeck, 2 s time constant)")
    pass_margin_m: float = bounded(10.0, 5.0, 100.0, doc="the pass is won when the ego's centre is this far ahead "
                                   "of the lead's (5 m: the cars touch)")
    back_in_lane_m: float = bounded(1.0, 0.0, 2.0, doc="... and the ego is back within this of its lane centre")
    min_steps_ahead: int = bounded(600, 1, 100_000, doc="episode starts leave at least this many steps (1/30 s) "
                                   "of recorded road ahead (a pass at the slowest closing speed takes ~15 s)")
    reward: OvertakeReward = field(default_factory=OvertakeReward)
    """The reward's terms and weights."""

    def __post_init__(self) -> None:
        for name in ("lead_gap_m", "lead_speed_fraction"):
            lo, hi = getattr(self, name)
            if lo > hi:
                raise ParamsError(f"{name}: {quote([lo, hi])} must be a range [a, b] with a <= b")
        if self.lead_speed_fraction[1] >= 1.0:
            raise ParamsError(f"lead_speed_fraction: {quote(list(self.lead_speed_fraction))} must stay below 1 "
                              "(the ego drives at the trace speed, so a lead as fast can never be passed)")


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
