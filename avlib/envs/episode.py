"""The Gymnasium rule that an episode, once over, takes no more steps: ``step`` raises until ``reset``.

Without it, stepping an environment after a termination (``max_rotation``, a crash) quietly continues the
episode with ``terminated=False`` and a reward near 1, which silently corrupts any loop that misses a ``done``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

StepResult = tuple[Any, float, bool, bool, dict]


def ends_episodes(step: Callable[..., StepResult]) -> Callable[..., StepResult]:
    """Decorate an environment's ``step``: after a step that terminated or truncated, the next one raises
    ``RuntimeError("the episode has ended (<cause>); call reset()")``.

    The environment's ``reset`` must set ``self._steps = 0`` and its ``step`` must count steps in it (every
    avlib environment does); that is how a new episode is told apart from the ended one, without the
    decorator touching ``reset``. The cause is ``info["terminal"]``, or ``time_limit`` for a truncation.
    """

    @functools.wraps(step)
    def guarded(self: Any, action: Any) -> StepResult:
        ended = self.__dict__.get("_episode_end")
        if ended is not None and ended[0] == self._steps:
            raise RuntimeError(f"the episode has ended ({ended[1]}); call reset()")
        result = step(self, action)
        _, _, terminated, truncated, info = result
        cause = info.get("terminal") or ("time_limit" if truncated else "terminated")
        self._episode_end = (self._steps, cause) if terminated or truncated else None
        return result

    return guarded
