"""Reference policies for every learning curve: doing nothing, and scripted drivers that see the ground truth.

- ``zero``: the zero action (curvature 0 in VISTA, straight steering in Racecar) — what "no learning" scores.
- ``scripted``: a lane follower by pure pursuit, on the recorded path (VISTA) or the centre line (Racecar); it
  ignores the obstacle, so on the obstacle task it shows what lane keeping alone earns.
- ``avoider`` (VISTA obstacle task only): the same pure pursuit on a path that swerves around the obstacle to
  the side with more room and comes back — what passing earns under a reward variant.
- on the overtaking task ``scripted`` is the overtaker (pure pursuit into the passing lane, past the lead car and
  back) and ``lane_follower`` the lane follower, which ignores the lead car.

Baselines are evaluated on the protocol's evaluation seeds (:func:`avlib.seeding.eval_seed` of every seed of the
active profile), through the same episode loop as the learners' evaluation, and written one row per episode
(:data:`COLUMNS`) to ``<out>/<suite>.csv`` for the analysis.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from avlib.config import Params
    from avlib.envs.vista.env import DriverState

BASELINES = ("zero", "scripted")
"""The baselines drawn beside every learning curve."""
COLUMNS = ("suite", "env_id", "reward", "baseline", "episode", "seed", "return", "steps", "completion", "distance_m",
           "terminal")
"""Columns of a baselines CSV (one row per evaluation episode)."""

PASS_CLEARANCE_M = 2.1
"""Centre-to-centre lateral distance the avoider keeps from the obstacle (the cars are 2 m wide)."""


def pursuit_curvature(ego: tuple[float, float, float], target: tuple[float, float]) -> float:
    """Pure pursuit: the curvature of the circle from ``ego`` (x, y, heading) through ``target`` (x, y)."""
    dx, dy = target[0] - ego[0], target[1] - ego[1]
    left = -math.sin(ego[2]) * dx + math.cos(ego[2]) * dy
    return 2.0 * left / max(dx * dx + dy * dy, 1e-6)


def avoid_offset(arc_m: float, obstacle: tuple[float, float] | None, half_width: float) -> float:
    """Lateral target (positive right) of the avoider at ``arc_m``: swerve within 30 m before to 8 m after the obstacle.

    The side with more road is taken; the offset is ``PASS_CLEARANCE_M`` from the obstacle's centre, kept on the
    road (an obstacle that leaves room is passed with less swerve), ramped in and out with a smooth step.
    """
    if obstacle is None:
        return 0.0
    obs_arc, obs_lat = obstacle
    side = -1.0 if obs_lat >= 0.0 else 1.0  # obstacle right (positive): pass on the left
    target = obs_lat + side * PASS_CLEARANCE_M
    limit = half_width - 0.05
    target = min(max(target, -limit), limit)
    if abs(target - obs_lat) >= PASS_CLEARANCE_M and abs(obs_lat) >= PASS_CLEARANCE_M:
        target = 0.0  # the obstacle leaves the lane centre free
    before, after = obs_arc - arc_m, arc_m - obs_arc
    if before > 30.0 or after > 8.0 + 10.0:
        return 0.0
    ramp = 1.0 if -8.0 <= before <= 15.0 else (30.0 - before) / 15.0 if before > 15.0 else (18.0 - after) / 10.0
    ramp = min(max(ramp, 0.0), 1.0)
    return target * ramp * ramp * (3.0 - 2.0 * ramp)


class VistaPursuit:
    """Pure pursuit on the recorded path of a VISTA env (optionally around the obstacle).

    Args:
        lookahead_s: look-ahead time; the look-ahead distance is ``max(5 m, lookahead_s x speed)``.
        avoid: follow :func:`avoid_offset` instead of the path itself.
    """

    def __init__(self, lookahead_s: float = 0.8, avoid: bool = False) -> None:
        self.lookahead_s, self.avoid = lookahead_s, avoid

    def __call__(self, env: Any) -> np.ndarray:
        from avlib.envs.vista.dynamics import compose

        state: DriverState = env.unwrapped.driver_state()
        path = state.path
        arc = state.arc_m
        ahead = arc + max(5.0, self.lookahead_s * state.speed)
        offset = avoid_offset(ahead, state.obstacle, env.unwrapped.rules.half_width) if self.avoid else 0.0
        target = compose(path.pose_at_arc(ahead), offset, 0.0, 0.0)
        kappa = min(max(pursuit_curvature(state.ego, target[:2]), -state.max_curvature), state.max_curvature)
        return np.array([kappa], np.float32)


    def reset(self, env: Any) -> None:
        """Nothing to forget between episodes."""


class VistaOvertaker:
    """The overtaking task's scripted driver: pure pursuit into the passing lane at once, past the lead car, and
    back once its rear clears the lead's front by ``clearance_m``; its curvature stays within ``steer_share`` of
    the steering limit, so a lane change never ends the episode by ``max_rotation``.
    """

    def __init__(self, lookahead_s: float = 1.2, clearance_m: float = 2.0, steer_share: float = 0.9) -> None:
        self.lookahead_s, self.clearance_m, self.steer_share = lookahead_s, clearance_m, steer_share
        self._returning = False

    def reset(self, env: Any) -> None:
        """Start each episode heading for the passing lane."""
        self._returning = False

    def __call__(self, env: Any) -> np.ndarray:
        from avlib.envs.vista.dynamics import compose

        task = env.unwrapped
        state: DriverState = task.driver_state()
        path = state.path
        arc = state.arc_m
        lead_arc = state.obstacle[0]
        self._returning = self._returning or lead_arc - arc <= -(task.car.length + self.clearance_m)
        offset = 0.0 if self._returning else -task.config.lane_width
        ahead = arc + max(5.0, self.lookahead_s * state.speed)
        target = compose(path.pose_at_arc(ahead), offset, 0.0, 0.0)
        bound = min(state.max_curvature, self.steer_share * task.rules.steering.curvature_limit)
        return np.array([min(max(pursuit_curvature(state.ego, target[:2]), -bound), bound)], np.float32)


class ZeroAction:
    """The zero action of the env's Box."""

    def reset(self, env: Any) -> None:
        """Nothing to forget between episodes."""

    def __call__(self, env: Any) -> np.ndarray:
        return np.zeros(env.action_space.shape, np.float32)


class RacecarPursuit:
    """Pure pursuit on a Racecar env's centre line (:class:`avlib.envs.racecar.driver.PurePursuit`)."""

    def reset(self, env: Any) -> None:
        """Bind a fresh driver to ``env`` (it keeps a search hint along the centre line)."""
        from avlib.envs.racecar.driver import PurePursuit

        self.driver = PurePursuit(env)

    def __call__(self, env: Any) -> np.ndarray:
        return self.driver()


SCRIPTED = {"vista": {"scripted": VistaPursuit, "avoider": lambda: VistaPursuit(avoid=True)},
            "vista_overtake": {"scripted": VistaOvertaker, "lane_follower": VistaPursuit},
            "racecar": {"scripted": RacecarPursuit}}
"""The scripted drivers of each task (by its ``params.envs`` entry), besides the zero action; ``scripted`` is the
one drawn beside every learning curve (on the overtaking task: the overtaker)."""


def policy_for(name: str, env_id: str) -> ZeroAction | VistaPursuit | VistaOvertaker | RacecarPursuit:
    """The baseline ``name`` (``zero``, or a scripted driver of :data:`SCRIPTED`) for an avlib environment id."""
    from avlib.envs import suite_of

    drivers = {"zero": ZeroAction, **SCRIPTED[suite_of(env_id)]}
    if name not in drivers:
        raise ValueError(f"baseline {name!r} is not defined for {env_id}; choose {', '.join(drivers)}")
    return drivers[name]()


def drive_baseline(env: Any, policy: ZeroAction | VistaPursuit | RacecarPursuit, seed: int) -> dict[str, Any]:
    """One episode of a baseline (reset with ``seed``) until termination or the time limit (as the evaluation)."""
    from avlib.train.evaluate import episode_result

    env.reset(seed=seed)
    policy.reset(env)
    total, steps = 0.0, 0
    while True:
        _, reward, terminated, truncated, info = env.step(policy(env))
        total += float(reward)
        steps += 1
        if terminated or truncated:
            break
    return episode_result(total, steps, terminated, truncated, info)


def evaluation_seeds(params: Params, episodes: int) -> list[tuple[int, int, int]]:
    """``(run seed, episode, env seed)`` of the first ``episodes`` evaluation episodes of every profile seed."""
    from avlib.seeding import eval_seed

    p = params.protocol
    return [(seed, ep + 1, eval_seed(seed, ep, p.eval_seed_offset, 0, p.eval_episodes))
            for seed in params.budget.seeds for ep in range(episodes)]


def baseline_episodes(params: Params, suite: str, baselines: tuple[str, ...] = BASELINES, episodes: int = 10,
                      env_overrides: dict[str, Any] | None = None,
                      traces: list[str | Path] | None = None) -> list[dict[str, Any]]:
    """Rows of :data:`COLUMNS`: each baseline on the evaluation seeds of ``suite``'s task, with its overrides.

    Args:
        suite: a key of ``params.suites`` with experiments (its task is where they are listed).
        episodes: evaluation episodes per profile seed.
        env_overrides: task settings merged over the suite's (e.g. a smaller camera in tests).
    """
    from avlib.train.envs import env_kwargs, make_env, max_episode_steps

    env_id, overrides = params.suite_env(suite)
    kwargs = {**env_kwargs(env_id, "cnn", params, traces), **overrides, **(env_overrides or {})}
    reward = kwargs.get("reward", "default")
    env = make_env(env_id, kwargs, max_episode_steps(env_id, params))
    rows = []
    try:
        for name in baselines:
            policy = policy_for(name, env_id)
            for seed, episode, env_seed in evaluation_seeds(params, episodes):
                result = drive_baseline(env, policy, env_seed)
                rows.append({"suite": suite, "env_id": env_id, "reward": reward, "baseline": name,
                             "episode": episode, "seed": seed, **result})
    finally:
        env.close()
    return rows


def write_rows(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Write baseline rows as CSV (atomically; a quantity the env does not report is an empty cell)."""
    from avlib.io import write_text
    from avlib.train.records import csv_text

    write_text(Path(path), csv_text(rows, COLUMNS))
    return Path(path)
