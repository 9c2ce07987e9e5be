"""``--only`` patterns of ``avlib reproduce`` and ``avlib sweep``: each must pick at least one training stage.

A pattern that picks nothing (a typo) would otherwise plan "0 training stages" and exit 0, as if there were
nothing left to train; it is refused, naming the stages or runs it could have meant.
"""

from __future__ import annotations

import difflib
import fnmatch


def picks(pattern: str, name: str, run: str) -> bool:
    """Whether a shell-style ``pattern`` picks a training stage by its DVC name (``train@exp1-2``) or its
    run (``vista/a2c-cnn/trial2``, or a prefix of it such as ``vista/a2c-cnn``)."""
    return (fnmatch.fnmatchcase(name, pattern) or fnmatch.fnmatchcase(run, pattern)
            or fnmatch.fnmatchcase(run, pattern.rstrip("/") + "/*"))


def require_matches(patterns: list[str] | None, stages: list[tuple[str, str]], option: str = "--only") -> None:
    """Refuse a pattern of ``patterns`` (given to ``option``) that picks none of ``stages`` (``(name, run)`` pairs,
    every training stage).

    Raises:
        ValueError: one line naming the pattern and the closest stage names or runs.
    """
    for pattern in patterns or []:
        if any(picks(pattern, name, run) for name, run in stages):
            continue
        choices = sorted({n for n, _ in stages} | {r for _, r in stages} | {r.rsplit("/", 1)[0] for _, r in stages})
        close = difflib.get_close_matches(pattern.strip("*?"), choices, n=3, cutoff=0.4) or choices[:3]
        raise ValueError(f"{option} {pattern!r} picks no training stage; did you mean {', '.join(close)}? (by stage "
                         f"name, e.g. train@exp1-2, or run, e.g. vista/a2c-cnn or vista/a2c-cnn/trial2)")
