"""Bicycle dynamics, recorded-path reconstruction, re-localization and the reward formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avlib.envs.vista.config import VistaEnvConfig
from avlib.envs.vista.dynamics import CarGeometry, RecordedPath, arc_step, compose, integrate_path, relative_state
from avlib.envs.vista.obstacle import footprint
from avlib.envs.vista.reward import CRASH_OVERLAP, EgoCollider, StepState, TaskRules, lane_reward, overlap_fraction


def _euler_bicycle(pose, curvature, speed, duration, n=20000):
    """VISTA's StateDynamics ODE (x' = v cos, y' = v sin, yaw' = v/L tan(delta)), integrated finely."""
    car = CarGeometry()
    x, y, h = pose
    dt = duration / n
    rate = speed / car.wheel_base * math.tan(car.tire_angle(curvature))
    for _ in range(n):
        x, y = x + speed * math.cos(h + 0.5 * rate * dt) * dt, y + speed * math.sin(h + 0.5 * rate * dt) * dt
        h += rate * dt
    return x, y, h


@pytest.mark.parametrize("curvature", [0.0, 0.02, -0.1, 0.3])
def test_arc_step_is_the_exact_bicycle_solution(curvature):
    start = (1.0, -2.0, 0.4)
    got = arc_step(start, curvature, 12.0 / 30.0)
    want = _euler_bicycle(start, curvature, 12.0, 1.0 / 30.0)
    assert got == pytest.approx(want, abs=1e-7)


def test_steering_reading_and_bounds():
    car = CarGeometry()
    assert car.max_curvature == pytest.approx(math.tan(0.75) / 2.78)
    kappa_130 = math.tan(math.radians(130.0 / 14.7)) / 2.78
    assert car.steering_wheel_deg(kappa_130) == pytest.approx(130.0)
    assert kappa_130 == pytest.approx(0.0559, abs=1e-4)


def test_integrate_path_constant_curvature_is_a_circle():
    n, k, v = 200, 0.05, 10.0
    t = np.arange(n) / 30.0
    poses = integrate_path(t, np.full(n, v), np.full(n, k))
    radius = np.hypot(poses[:, 0], poses[:, 1] - 1.0 / k)
    assert np.allclose(radius, 1.0 / k, atol=1e-9)
    assert np.allclose(poses[:, 2], k * v * t, atol=1e-12)


def test_relative_state_and_compose_are_inverse():
    ref = (3.0, -1.0, 2.5)
    rel = (0.7, -1.3, 0.2)
    ego = compose(ref, *rel)
    assert relative_state(ego, ref) == pytest.approx(rel)
    # Lateral is positive to the right: a car 1 m to the right of a pose heading +y sits at x + 1.
    assert relative_state((1.0, 0.0, math.pi / 2), (0.0, 0.0, math.pi / 2))[0] == pytest.approx(1.0)


def test_relocalization_steps_forward_and_interpolates_time():
    n = 50
    t = 100.0 + np.arange(n) / 30.0
    path = RecordedPath(t, np.full(n, 15.0), np.full(n, 0.01), np.arange(n) + 7)
    s = 0.3 * (path.arc[21] - path.arc[20]) + path.arc[20]
    ego = compose(path.pose_at_arc(s), 0.4, 0.0, 0.05)
    loc = path.relocalize(ego, 3)
    assert loc.index == 20 and not loc.at_end
    assert loc.time == pytest.approx(t[20] + 0.3 / 30.0, abs=2e-4)
    assert loc.relative[0] == pytest.approx(0.4, abs=2e-3) and loc.relative[2] == pytest.approx(0.05, abs=3e-3)
    # Never searched backward (VISTA only steps its human copy forward), and the last pose means the route ends.
    assert path.relocalize(path.pose(5), 10).index == 10
    assert path.relocalize(compose(path.pose(n - 1), 0.0, 3.0, 0.0), 40).at_end


@pytest.mark.parametrize("lateral", [0.0, 0.5, -1.0, 1.9, 2.5])
def test_lane_reward_is_eq_4(lateral):
    assert lane_reward(lateral, 4.0) == pytest.approx(1.0 - (abs(lateral) / 2.0) ** 2)


def test_collider_equals_the_formula_on_constructed_poses():
    from shapely import Polygon

    rng = np.random.default_rng(0)
    collider = EgoCollider(5.0, 2.0, 5.0)
    hits = 0
    for _ in range(200):
        ego = (float(rng.uniform(-2, 2)), float(rng.uniform(-2, 2)), float(rng.uniform(-0.5, 0.5)))
        other = footprint((float(rng.uniform(-12, 12)), float(rng.uniform(-6, 6)), float(rng.uniform(-3, 3))), 5.0, 2.0)
        e = footprint(ego, 5.0, 2.0)
        direct, grown = collider.overlaps(ego, other)
        want_direct = Polygon(e).intersection(Polygon(other)).area / 10.0
        want_grown = Polygon(e).buffer(5.0).intersection(Polygon(other)).area / 10.0
        assert direct == pytest.approx(want_direct, abs=1e-9)
        assert grown == pytest.approx(want_grown, rel=1e-9, abs=1e-9)
        assert grown == pytest.approx(overlap_fraction(e, other, 5.0), abs=1e-12)
        terminal, reward = TaskRules(VistaEnvConfig(), CarGeometry()).judge(StepState(0.3, 0.0, 0.0, direct, grown, False))
        assert (terminal == "crash") == (want_direct > CRASH_OVERLAP)
        assert reward == pytest.approx(0.0 if terminal else 1.0 - (0.3 / 2.0) ** 2 - 10.0 * want_grown)
        hits += grown > 0
    assert hits > 20
