"""``checkpoint.pt``: everything a bit-identical resume needs, written atomically.

The checkpoint also carries the CSV rows, so it is the single source of truth: a resume rewrites
``episodes.csv`` from it, and a kill between the two atomic renames can never leave them disagreeing.
Loaded with ``torch.load(weights_only=True)`` (tensors and plain data only; no pickle of code), and every
key checked before use, so a damaged or hand-edited file gives one line naming it instead of a traceback.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from avlib import io as avio

FORMAT = 1
KEYS: dict[str, type | tuple[type, ...]] = {
    "spec": dict, "episode": int, "env_steps": int, "updates": int, "elapsed": (int, float), "rows": list,
    "policy": dict, "optimizer": dict, "rng": dict}
"""The keys of a format-1 checkpoint and their types."""
OPTIONAL: dict[str, type] = {"rollout": dict, "replay": dict, "algorithm": dict, "sittings": list}
"""Keys only some checkpoints hold: the on-policy collector's carried rollout (absent from checkpoints written
before PPO carried rollouts across episodes), the off-policy collector's replay buffer, an algorithm's further
state (SAC's temperature), the machines and commits the run has trained on so far (absent from checkpoints
written before ``run.json`` listed them)."""


class UnusableCheckpoint(ValueError):
    """A checkpoint that cannot be resumed: damaged, edited, or written with other settings (the message says which)."""


DAMAGED = "the file is damaged or was edited; move the run folder aside and train the run again"


def save(path: Path, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically.

    Raises:
        OutputError: the folder is read-only or the disk is full (the previous checkpoint is intact).
    """
    with avio.atomic_open(path, "wb") as fh:
        try:
            torch.save({"format": FORMAT, **state}, fh)
        except RuntimeError as exc:
            # torch reports a failed write as "enforce fail at inline_container.cc"; the OSError behind it says why.
            if isinstance(exc.__context__, OSError):
                raise exc.__context__ from None
            raise


def load(path: Path, device: torch.device) -> dict[str, Any]:
    """Read and check a checkpoint written by :func:`save`.

    Raises:
        UnusableCheckpoint: the file is not an avlib checkpoint of this format, or a key is missing or malformed
            (one line naming the file and the key).
    """
    try:
        state = torch.load(path, map_location=device, weights_only=True)
    except Exception as exc:  # torch raises many types for a broken file; report one clear line.
        raise UnusableCheckpoint(f"{path}: is not a readable checkpoint ({type(exc).__name__}); {DAMAGED}") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise UnusableCheckpoint(f"{path}: is not an avlib checkpoint of format {FORMAT}; {DAMAGED}")
    problem = _problem(state)
    if problem:
        raise UnusableCheckpoint(f"{path}: {problem}; {DAMAGED}")
    return state


def load_into(target: Any, weights: dict[str, Any]) -> None:
    """``target.load_state_dict(weights)`` (a module or an optimizer).

    Raises:
        ValueError: a wrong tensor shape or a missing or unknown key, as one line (the caller adds the file).
    """
    try:
        target.load_state_dict(weights)
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        lines = [line.strip() for line in str(exc).strip().splitlines() if line.strip()]
        detail = lines[1] if len(lines) > 1 else (lines[0] if lines else type(exc).__name__)  # past torch's preamble
        raise ValueError(f"its weights do not fit the network its spec describes ({detail.rstrip('.')}); {DAMAGED}") from None


def _problem(state: dict[str, Any]) -> str | None:
    """What is wrong with a loaded checkpoint's keys, or ``None``."""
    from avlib.train.spec import RunSpec

    for key, kind in {**KEYS, **OPTIONAL}.items():
        value = state.get(key)
        if key not in state:
            if key in OPTIONAL:
                continue
            return f"key {key!r} is missing"
        if isinstance(value, bool) or not isinstance(value, kind):
            return f"key {key!r} has the wrong type ({type(value).__name__})"
    try:
        spec = RunSpec.from_data(state["spec"])
    except ValueError as exc:
        return str(exc)
    if not 0 <= state["episode"] <= spec.episodes or len(state["rows"]) != state["episode"]:
        return f"'episode' {state['episode']} does not match its {len(state['rows'])} rows and {spec.episodes} episodes"
    if not all(isinstance(s, dict) and isinstance(s.get("first_episode"), int) for s in state.get("sittings", [])):
        return "'sittings' holds entries that are not sittings"
    if not all(isinstance(v, torch.Tensor) for v in state["policy"].values()):
        return "'policy' holds values that are not tensors"
    for key in ("policy", "optimizer", "algorithm"):
        where = _not_finite(state.get(key, {}))
        if where is not None:
            return f"'{key}' holds NaN/inf values ({where or key}; the run diverged, or the file was edited)"
    return None


def _not_finite(tree: Any, where: str = "") -> str | None:
    """The path of the first floating-point tensor in ``tree`` (nested dicts and lists) holding a NaN or inf."""
    if isinstance(tree, torch.Tensor):
        return where if tree.is_floating_point() and not bool(torch.isfinite(tree).all()) else None
    items = tree.items() if isinstance(tree, dict) else enumerate(tree) if isinstance(tree, (list, tuple)) else ()
    for key, value in items:
        found = _not_finite(value, f"{where}.{key}" if where else str(key))
        if found is not None:
            return found
    return None
