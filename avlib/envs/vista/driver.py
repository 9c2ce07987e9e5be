"""The "human" driver of the recordings: follows its lane with small, natural, seeded wander.

A lane-keeping feedback law on the lane's curvature, lateral offset and heading error, steering towards a
slowly wandering target offset (an Ornstein-Uhlenbeck process), with a little steering jitter and a
speed that drifts between 8 and 12 m/s and eases off in bends. Poses integrate the recorded speed and
curvature exactly (constant-curvature arcs between frames), so the trace's speed and yaw rate reproduce
the path that was rendered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from avlib.envs.vista.roads import RoadPolyline


@dataclass(frozen=True)
class Drive:
    """A recorded drive: per-frame times (s), speeds (m/s), yaw rates (rad/s) and poses (x, y, heading)."""

    times: np.ndarray
    speeds: np.ndarray
    yaw_rates: np.ndarray
    poses: np.ndarray


def _ou(rng: np.random.Generator, n: int, dt: float, tau: float, sigma: float) -> np.ndarray:
    """A stationary Ornstein-Uhlenbeck series (time constant ``tau`` s, standard deviation ``sigma``)."""
    a = math.exp(-dt / tau)
    noise = rng.normal(0.0, sigma * math.sqrt(1 - a * a), n)
    out = np.empty(n)
    out[0] = rng.normal(0.0, sigma)
    for k in range(1, n):  # n is the frame count: a few thousand scalar steps
        out[k] = a * out[k - 1] + noise[k]
    return out


def drive_lane(lane: RoadPolyline, n: int, fps: float, rng: np.random.Generator, start_s: float = 40.0,
               t0: float = 1627300000.0) -> Drive:
    """Drive ``n`` frames along ``lane`` from arc length ``start_s``."""
    dt = 1.0 / fps
    kappa_lane = np.gradient(lane.heading, lane.s)
    wander = np.clip(_ou(rng, n, dt, 4.0, 0.12), -0.35, 0.35)
    jitter = _ou(rng, n, dt, 0.4, 6e-4)
    speed_drift = _ou(rng, n, dt, 6.0, 0.6)
    omega, zeta = 0.9, 0.8  # lateral response of the driver, rad/s and damping
    xy, heading = lane.at(start_s)
    normal = np.array([-math.sin(heading), math.cos(heading)])
    x, y = xy + wander[0] * normal
    psi = float(heading)
    poses, speeds, kappas = np.empty((n, 3)), np.empty(n), np.empty(n)
    for k in range(n):
        s, lat, lane_psi = lane.project(np.array([x, y]))
        k_lane = float(np.interp(s, lane.s, kappa_lane))
        v = float(np.clip(10.0 + speed_drift[k] - 60.0 * abs(k_lane), 8.0, 12.0))
        e_psi = (psi - lane_psi + math.pi) % (2 * math.pi) - math.pi
        kappa = k_lane - (omega**2 * (lat - wander[k]) + 2 * zeta * omega * v * math.sin(e_psi)) / v**2 + jitter[k]
        poses[k], speeds[k], kappas[k] = (x, y, psi), v, kappa
        x, y, psi = _arc(x, y, psi, kappa, v * dt)
    # Times exactly as the trace's CSV files will hold them (microseconds), so the world file agrees bit for bit.
    times = np.array([float(f"{t:.6f}") for t in t0 + np.arange(n) * dt])
    return Drive(times=times, speeds=speeds, yaw_rates=speeds * kappas, poses=poses)


def _arc(x: float, y: float, psi: float, kappa: float, ds: float) -> tuple[float, float, float]:
    """Advance ``ds`` m along a constant-curvature arc."""
    if abs(kappa) < 1e-9:
        return x + ds * math.cos(psi), y + ds * math.sin(psi), psi
    new_psi = psi + kappa * ds
    return (x + (math.sin(new_psi) - math.sin(psi)) / kappa, y - (math.cos(new_psi) - math.cos(psi)) / kappa, new_psi)
