"""The simulators behind the Gymnasium API, and the task registry (:mod:`avlib.envs.tasks`) that names them.

Entry points are strings, so registering costs nothing until an environment is made.
"""

from __future__ import annotations

import gymnasium

from avlib.envs.tasks import RACECAR_LANE, VISTA_LANE, VISTA_OBSTACLE, VISTA_OVERTAKE, VISTA_REAL_OBSTACLE, environments

__all__ = ["RACECAR_LANE", "VISTA_LANE", "VISTA_OBSTACLE", "VISTA_OVERTAKE", "VISTA_REAL_OBSTACLE", "register_envs"]


def register_envs() -> None:
    """Register every Gymnasium id of every registered task (idempotent; ids added since are registered too)."""
    for env_id, env in environments().items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=env.entry_point, max_episode_steps=env.max_episode_steps)
