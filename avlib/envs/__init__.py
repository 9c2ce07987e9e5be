"""Environment registry: the paper's two simulators behind the Gymnasium API.

Entry points are strings, so registering costs nothing until an environment is made.
"""

from __future__ import annotations

import gymnasium

VISTA_OBSTACLE = "avlib/VistaLaneObstacle-v0"
VISTA_LANE = "avlib/VistaLane-v0"
VISTA_OVERTAKE = "avlib/VistaOvertake-v0"
"""Beyond the paper: overtaking a slower lead car (:mod:`avlib.envs.vista.overtake`)."""
RACECAR_LANE = "avlib/RacecarLane-v0"
VISTA_REAL_OBSTACLE = "avlib/VistaRealLaneObstacle-v0"
"""The same task on the real VISTA 2.0.6 simulator (optional extra: ``make vista``)."""

_ENTRY_POINTS = {
    VISTA_OBSTACLE: ("avlib.envs.vista.env:VistaLaneObstacleEnv", 1000),
    VISTA_LANE: ("avlib.envs.vista.env:VistaLaneEnv", 1000),
    VISTA_OVERTAKE: ("avlib.envs.vista.overtake:VistaOvertakeEnv", 1000),
    RACECAR_LANE: ("avlib.envs.racecar.env:RacecarLaneEnv", 3000),
    VISTA_REAL_OBSTACLE: ("avlib.envs.vista_real.env:VistaRealLaneObstacleEnv", 1000),
}


def register_envs() -> None:
    """Register every avlib environment with Gymnasium (idempotent)."""
    for env_id, (entry_point, max_steps) in _ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=entry_point, max_episode_steps=max_steps)


SETTINGS_OF = {VISTA_OBSTACLE: "vista", VISTA_LANE: "vista", VISTA_REAL_OBSTACLE: "vista",
               VISTA_OVERTAKE: "vista_overtake", RACECAR_LANE: "racecar"}
"""Which ``params.envs`` entry holds the task settings of each avlib environment."""


def suite_of(env_id: str) -> str:
    """The ``params.envs`` entry (``"vista"``, ``"vista_overtake"`` or ``"racecar"``) an environment id takes its
    settings from; other ids with ``Vista`` or ``Racecar`` in their name take the simulator's paper task's."""
    if env_id in SETTINGS_OF:
        return SETTINGS_OF[env_id]
    if "Vista" in env_id:
        return "vista"
    if "Racecar" in env_id:
        return "racecar"
    raise ValueError(f"unknown environment id {env_id!r}; choose one of {', '.join(_ENTRY_POINTS)}")
