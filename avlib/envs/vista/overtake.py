"""Beyond the paper (its future work): overtaking a slower lead car in the VISTA-style simulator.

The road of every recorded trace has two lanes: the recorded one and, to its left, the road's other lane (the
recorder paints both, with a dashed centre line). A lead car drives ahead of the ego along the recorded path, in
the ego's lane, slower than the recording; the ego's speed is the trace's, as in the paper's tasks, so the ego
must pass it by the other lane and come back, or hit it. The lead car is drawn into every view by the obstacle
renderer at its moving pose.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from avlib.envs.vista.config import OvertakeConfig
from avlib.envs.vista.dynamics import CarGeometry, RecordedPath
from avlib.envs.vista.env import VistaLaneEnv, start_sampler
from avlib.envs.vista.obstacle import PAINTS, ObstacleCar
from avlib.envs.vista.reward import CRASH_OVERLAP, EgoCollider, SteeringLimit

OWN_LANE, PASSING_LANE = 0, 1
"""``info["lane_index"]``: the recorded lane, and the lane to its left."""
LEAD_NOISE_TAU_S = 2.0
"""Time constant of the lead car's speed noise."""
FAILURES = ("crash", "off_road", "max_rotation")
"""Terminal causes that are the agent's failure; ``passed`` is the success, ``route_end`` the recording's end."""


class LeadCar:
    """The lead car's motion along the recorded path: ``fraction`` of the trace speed where it is, with
    multiplicative Ornstein-Uhlenbeck noise of standard deviation ``noise`` (drawn from ``rng``)."""

    def __init__(self, path: RecordedPath, arc_m: float, fraction: float, noise: float, rng: np.random.Generator,
                 dt: float) -> None:
        self.path, self.arc_m, self.fraction, self.dt = path, float(arc_m), float(fraction), dt
        self._rng, self._noise = rng, noise
        self._decay = math.exp(-dt / LEAD_NOISE_TAU_S)
        self._kick = noise * math.sqrt(1.0 - self._decay**2)
        self.deviation = float(rng.normal(0.0, noise)) if noise > 0 else 0.0
        """The current relative speed deviation."""

    @property
    def pose(self) -> tuple[float, float, float]:
        """``(x, y, heading)`` on the recorded path (held at its end once the lead runs out of recording)."""
        return self.path.pose_at_arc(self.arc_m)

    @property
    def speed(self) -> float:
        """m/s now: the fraction of the trace speed at the lead's place, with its noise (never negative)."""
        i = min(int(np.searchsorted(self.path.arc, self.arc_m)), len(self.path) - 1)
        return max(self.fraction * float(self.path.speeds[i]) * (1.0 + self.deviation), 0.0)

    def step(self) -> None:
        """Drive one step, then update the speed noise."""
        self.arc_m += self.speed * self.dt
        if self._noise > 0:
            self.deviation = self._decay * self.deviation + self._kick * float(self._rng.normal())


@dataclass(frozen=True)
class OvertakeStep:
    """What one step of the overtaking task is judged on."""

    lateral_m: float
    """Ego offset from the recorded path (positive right; the passing lane's centre is at ``-lane_width``)."""
    yaw_rad: float
    curvature: float
    crash_overlap: float
    """``|P_ego ∩ P_lead| / |P_ego|``."""
    gap_before_m: float
    """Lead centre minus ego centre along the route before the step (positive: the lead is ahead)."""
    gap_m: float
    """The same after the step."""
    at_route_end: bool


class OvertakeRules:
    """Termination and reward of the overtaking task (:class:`~avlib.envs.vista.config.OvertakeReward`).

    Causes are checked in the order crash, off_road (beyond the right edge of the ego's lane or the left edge of
    the passing lane), max_rotation, passed (``pass_margin_m`` ahead of the lead and back within
    ``back_in_lane_m`` of the lane centre), route_end.
    """

    def __init__(self, config: OvertakeConfig, car: CarGeometry) -> None:
        self.config = config
        self.half_lane = config.lane_width / 2.0
        self.steering = SteeringLimit(config, car)

    def lane_index(self, lateral_m: float) -> int:
        """:data:`OWN_LANE` or :data:`PASSING_LANE`: which lane the ego's centre is in."""
        return OWN_LANE if lateral_m > -self.half_lane else PASSING_LANE

    def off_centre_m(self, lateral_m: float) -> float:
        """Distance from the centre of the nearest lane."""
        return abs(lateral_m) if self.lane_index(lateral_m) == OWN_LANE else abs(lateral_m + self.config.lane_width)

    def passed(self, gap_m: float) -> bool:
        """The ego is at least ``pass_margin_m`` ahead of the lead car."""
        return gap_m <= -self.config.pass_margin_m

    def judge(self, state: OvertakeStep) -> tuple[str | None, float]:
        """``(terminal cause or None, reward)`` of one step."""
        cfg, weights = self.config, self.config.reward
        lateral = state.lateral_m
        if state.crash_overlap > CRASH_OVERLAP:
            return "crash", -weights.crash_penalty
        if lateral > self.half_lane or lateral < -3.0 * self.half_lane:
            return "off_road", -weights.failure_penalty
        if self.steering.exceeded(state.curvature, state.yaw_rad):
            return "max_rotation", -weights.failure_penalty
        if self.passed(state.gap_m) and abs(lateral) <= cfg.back_in_lane_m:
            return "passed", weights.pass_bonus
        if state.at_route_end:
            return "route_end", 0.0
        margin = -cfg.pass_margin_m
        gained = max(state.gap_before_m, margin) - max(state.gap_m, margin)
        lane = 1.0 - (self.off_centre_m(lateral) / self.half_lane) ** 2
        weight = weights.lane_weight if self.lane_index(lateral) == OWN_LANE else weights.passing_lane_weight
        return None, weight * lane + weights.progress_weight * gained


_DOC = """Overtaking a slower lead car by the road's second lane (beyond the paper: its future work).

    ## Description
    The VISTA-style simulator of the paper's tasks (:class:`avlib.envs.vista.env.VistaLaneEnv`: views
    synthesized from the recorded frames, speed from the recording, steering by curvature). The recorded roads
    have two lanes of ``lane_width``: the recorded one and the passing lane to its left. A lead car starts
    U[``lead_gap_m``] m ahead in the ego's lane and drives along the recorded path at U[``lead_speed_fraction``]
    of the trace speed (drawn per episode) with Ornstein-Uhlenbeck speed noise (``lead_speed_noise``, 2 s); it
    is drawn into every view at its moving pose. Since the ego keeps the trace speed, the only way on is past
    it.

    ## Action Space
    ``Box(-0.3354, 0.3354, (1,), float32)``: curvature in 1/m, positive turns left (the paper's action, so the
    paper's policies apply unchanged); ``action_box`` and the steering limit as in the paper's task.

    ## Observation Space
    As the paper's task: ``obs="cnn"`` the 70x310 ROI, ``obs="vit"`` 144x144, uint8 RGB.

    ## Rewards
    :class:`avlib.envs.vista.config.OvertakeReward`: per step ``1 - (d / (lane_width / 2))^2`` (``d``: distance
    from the centre of the lane the ego is in) times ``lane_weight`` in the own lane and ``passing_lane_weight``
    in the passing lane, plus ``progress_weight`` per metre gained on the lead car until ``pass_margin_m``
    ahead; ``pass_bonus`` on a completed pass, ``-crash_penalty`` on a crash, ``-failure_penalty`` on leaving
    the road or the steering limit.

    ## Starting State
    As the paper's task (VISTA's start draw), among frames with ``lead_gap_m`` plus a car length and
    ``min_steps_ahead`` steps of recorded road ahead; the ego starts on the recorded pose.

    ## Episode Termination
    ``terminated`` with ``info["terminal"]`` ``"crash"`` (footprint overlap with the lead car above 5 %),
    ``"off_road"`` (right of the ego's lane or left of the passing lane), ``"max_rotation"``, ``"passed"`` (the
    success: ``pass_margin_m`` ahead of the lead car and within ``back_in_lane_m`` of the own lane's centre) or
    ``"route_end"``, checked in that order; ``truncated`` after ``max_episode_steps``.

    ``info`` holds the paper task's keys plus ``lead_gap_m`` (lead centre minus ego centre along the route,
    positive while the lead is ahead), ``lane_index`` (0 own lane, 1 passing lane), ``passed`` (the ego is
    ``pass_margin_m`` ahead) and ``lead_speed_mps``.

    ## Arguments
    ``gymnasium.make("avlib/VistaOvertake-v0", trace_paths=None, obs="cnn", render_mode=None, **task)``:
    ``task`` any field of :class:`avlib.envs.vista.config.OvertakeConfig`.
    """


class VistaOvertakeEnv(VistaLaneEnv):
    __doc__ = _DOC
    config_class = OvertakeConfig

    def _setup_task(self) -> None:
        cfg = self.config
        self._starts = start_sampler(self.routes, cfg, self.car, cfg.lead_gap_m[1] + self.car.length, "lead_gap_m")
        self.rules = OvertakeRules(cfg, self.car)
        self._collider = EgoCollider(self.car.length, self.car.width, 0.0)
        self._lead: LeadCar | None = None
        self._gap = 0.0

    def _reset_task(self) -> None:
        cfg = self.config
        gap = self.np_random.uniform(*cfg.lead_gap_m)
        fraction = self.np_random.uniform(*cfg.lead_speed_fraction)
        paint = PAINTS[int(self.np_random.integers(len(PAINTS)))]
        self._lead = LeadCar(self._path, float(self._path.arc[self._start] + gap), fraction, cfg.lead_speed_noise,
                             self.np_random, self.car.dt)
        self._obstacle = ObstacleCar(self._lead.pose, paint, self.car.length, self.car.width, self.car.wheel_base)
        self._obstacle_lateral = 0.0
        self._sync_lead()

    def _sync_lead(self) -> None:
        """Keep the drawn car, the scripted drivers' view of it and the gap on the lead's current place."""
        self._obstacle_arc = self._lead.arc_m
        self._gap = self._lead.arc_m - self._ego_arc()

    def _ego_arc(self) -> float:
        return float(self._path.arc[self._loc.index] + self._loc.relative[1])

    def _move_others(self) -> None:
        self._lead.step()
        self._obstacle.move_to(self._lead.pose)

    def _outcome(self, kappa: float) -> tuple[str | None, float]:
        before = self._gap
        self._sync_lead()
        lateral, _, yaw = self._loc.relative
        crash = self._collider.overlaps(self._ego, self._obstacle.footprint)[0]
        return self.rules.judge(OvertakeStep(lateral, yaw, kappa, crash, before, self._gap, self._loc.at_end))

    def _info(self, terminal: str | None) -> dict:
        info = super()._info(terminal)
        info.update(lead_gap_m=self._gap, lane_index=self.rules.lane_index(self._loc.relative[0]),
                    passed=self.rules.passed(self._gap), lead_speed_mps=self._lead.speed)
        return info
