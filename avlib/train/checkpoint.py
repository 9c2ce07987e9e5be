"""``checkpoint.pt``: everything a bit-identical resume needs, written atomically.

The checkpoint also carries the CSV rows, so it is the single source of truth: a resume rewrites
``episodes.csv`` from it, and a kill between the two atomic renames can never leave them disagreeing.
Loaded with ``torch.load(weights_only=True)`` (tensors and plain data only; no pickle of code).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from avlib import io as avio

FORMAT = 1


def save(path: Path, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically."""
    with avio.atomic_open(path, "wb") as fh:
        torch.save({"format": FORMAT, **state}, fh)


def load(path: Path, device: torch.device) -> dict[str, Any]:
    """Read a checkpoint written by :func:`save`.

    Raises:
        ValueError: the file is not an avlib checkpoint of this format.
    """
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # torch raises many types for a broken file; report one clear line.
        raise ValueError(f"{path}: is not a readable checkpoint ({type(exc).__name__}); delete it to start over") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{path}: is not an avlib checkpoint of format {FORMAT}")
    return state
