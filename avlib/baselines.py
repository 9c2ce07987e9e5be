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
(:data:`avlib.columns.BASELINE_COLUMNS`) to ``<out>/<suite>.csv`` for the analysis.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from avlib.columns import BASELINE_COLUMNS
from avlib.envs import tasks
from avlib.io import write_text
from avlib.seeding import eval_seed

if TYPE_CHECKING:
    from avlib.config import Params

BASELINES = ("zero", "scripted")
"""The baselines drawn beside every learning curve."""


class ZeroAction:
    """The zero action of the env's Box."""

    def reset(self, env: Any) -> None:
        """Nothing to forget between episodes."""

    def __call__(self, env: Any) -> np.ndarray:
        return np.zeros(env.action_space.shape, np.float32)


def policy_for(name: str, task: str) -> Any:
    """The baseline ``name`` of ``task``: ``zero``, or one of its scripted drivers (:attr:`avlib.envs.tasks.Task.drivers`)."""
    return ZeroAction() if name == "zero" else tasks.get(task).driver(name)()


def drive_baseline(env: Any, policy: Any, seed: int) -> dict[str, Any]:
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

    p = params.protocol
    return [(seed, ep + 1, eval_seed(seed, ep, p.eval_seed_offset, 0, p.eval_episodes))
            for seed in params.budget.seeds for ep in range(episodes)]


def baseline_episodes(params: Params, suite: str, baselines: tuple[str, ...] = BASELINES, episodes: int = 10,
                      env_overrides: dict[str, Any] | None = None,
                      traces: list[str | Path] | None = None) -> list[dict[str, Any]]:
    """Rows of :data:`~avlib.columns.BASELINE_COLUMNS`: each baseline on the evaluation seeds of ``suite``'s task,
    under the suite's settings (:meth:`~avlib.config.Params.for_suite`).

    Args:
        suite: a key of ``params.suites`` with experiments (its task is where they are listed).
        episodes: evaluation episodes per profile seed.
        env_overrides: task settings merged over the suite's (e.g. a smaller camera in tests).
    """
    from avlib.train.envs import env_kwargs, make_env, max_episode_steps

    task, params = params.task_of(suite), params.for_suite(suite)
    env_id = params.envs[task].id
    kwargs = {**env_kwargs(task, "cnn", params, traces), **(env_overrides or {})}
    reward = kwargs.get("reward", "default")
    env = make_env(env_id, kwargs, max_episode_steps(task, params))
    rows = []
    try:
        for name in baselines:
            policy = policy_for(name, task)
            for seed, episode, env_seed in evaluation_seeds(params, episodes):
                result = drive_baseline(env, policy, env_seed)
                rows.append({"suite": suite, "env_id": env_id, "reward": reward, "baseline": name,
                             "episode": episode, "seed": seed, **result})
    finally:
        env.close()
    return rows


def write_rows(rows: list[dict[str, Any]], path: str | Path) -> Path:
    """Write baseline rows as CSV (atomically; a quantity the env does not report is an empty cell)."""
    from avlib.train.records import csv_text

    write_text(Path(path), csv_text(rows, BASELINE_COLUMNS))
    return Path(path)
