"""Signed progress along a closed centre line: arc length driven, laps, wrong way.

Racecar-Gym takes ``abs`` of the progress change, which rewards driving backwards, and mis-handles the wrap at the
finish line; here the change is signed and the wrap is taken modulo the track length.
"""

from __future__ import annotations

import numpy as np

from avlib.envs.racecar.track import TrackCenterline

WRONG_WAY_M = 1.0
"""Driving this far behind the best progress reached counts as wrong way."""


class LapCounter:
    """Follows one car along ``line`` from its start point ``xy``.

    Attributes:
        driven_m: signed arc length driven since the start (negative when backwards).
        best_m: the largest ``driven_m`` so far (what completion and laps count).
        lateral: signed distance from the centre line, left positive.
        index: nearest centre-line point (the search window's centre for the next update).
    """

    def __init__(self, line: TrackCenterline, xy: np.ndarray) -> None:
        self.line = line
        self.s, self.lateral, self.index = line.project(np.asarray(xy, dtype=np.float64))
        self.driven_m = 0.0
        self.best_m = 0.0

    def update(self, xy: np.ndarray) -> float:
        """Move to ``xy``; returns this step's signed progress ``ds`` in metres."""
        s, self.lateral, self.index = self.line.project(np.asarray(xy, dtype=np.float64), hint=self.index)
        half = 0.5 * self.line.length
        ds = (s - self.s + half) % self.line.length - half
        self.s = s
        self.driven_m += ds
        self.best_m = max(self.best_m, self.driven_m)
        return float(ds)

    @property
    def lap(self) -> int:
        """Whole laps completed (never decreases)."""
        return int(self.best_m // self.line.length)

    @property
    def wrong_way(self) -> bool:
        """Whether the car is more than :data:`WRONG_WAY_M` behind its best progress."""
        return self.driven_m < self.best_m - WRONG_WAY_M
