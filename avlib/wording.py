"""How a count of things is worded wherever one is shown (tables, figures, ``paper/README.md``, messages)."""

from __future__ import annotations


def counted(value: object, noun: str) -> str:
    """A whole number and its noun, plural unless the number is 1 (``1 trial``, ``4 trials``); ``— trials`` for a
    missing number (None, NaN, NA)."""
    try:
        count = int(value)
    except (TypeError, ValueError):
        return f"— {noun}s"
    return f"{count} {noun}" if count == 1 else f"{count} {noun}s"
