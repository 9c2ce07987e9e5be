"""Seeding in one place: every random stream of a run is derived from its seed here.

A run is a pure function of (env, algorithm, model, seed, parameters) on CPU, so every random draw goes
through a stream this module seeds, and :func:`rng_state` / :func:`set_rng_state` capture and restore all
of them for a bit-identical resume.
"""

from __future__ import annotations

import os
import random
from typing import Any

import numpy as np

_SEED_STRIDE = 1_000_003
"""Prime stride between the training seeds of consecutive episodes, so worker seeds never collide."""


def seed_everything(seed: int, deterministic: bool = True) -> None:
    """Seed Python, NumPy and torch and (on request) make torch choose deterministic kernels.

    Args:
        seed: the run's seed.
        deterministic: call ``torch.use_deterministic_algorithms`` (warn-only, since a few CUDA kernels have
            no deterministic version) and turn cuDNN autotuning off; CPU results are then bit-identical.
    """
    import torch

    os.environ.setdefault("PYTHONHASHSEED", "0")
    # cuBLAS needs a fixed workspace to be deterministic; harmless on CPU.
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 - the legacy global stream, for code outside avlib that draws from it
    torch.manual_seed(seed)
    if deterministic:
        torch.use_deterministic_algorithms(True, warn_only=True)
        torch.backends.cudnn.deterministic = True
        torch.backends.cudnn.benchmark = False


def train_seeds(seed: int, episode: int, num_envs: int) -> list[int]:
    """Reset seeds of the training workers for protocol episode ``episode`` (0-based).

    Each episode reseeds its environments, so the environment state at an episode boundary is a pure
    function of (seed, episode) and a resumed run needs no simulator state.
    """
    base = (seed * _SEED_STRIDE + episode * num_envs) % 2**31
    return [(base + i) % 2**31 for i in range(num_envs)]


def eval_seed(seed: int, episode: int, offset: int, k: int = 0, eval_episodes: int = 1) -> int:
    """Reset seed of evaluation episode ``k`` after training episode ``episode``.

    ``offset`` (``protocol.eval_seed_offset``) moves evaluation seeds to a range disjoint from training:
    training uses ``seed * stride + [0, episodes * num_envs)``, evaluation ``seed * stride + offset + ...``,
    which do not overlap while ``episodes * num_envs <= offset`` (checked by the trainer).
    """
    return (seed * _SEED_STRIDE + offset + episode * eval_episodes + k) % 2**31


def rng_state() -> dict[str, Any]:
    """Every global random stream's state, in a form ``torch.load(weights_only=True)`` accepts."""
    import torch

    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002
    state: dict[str, Any] = {
        "python": _to_lists(random.getstate()),
        "numpy": {"kind": kind, "keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                  "has_gauss": int(has_gauss), "cached": float(cached)},
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore the streams captured by :func:`rng_state`."""
    import torch

    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
    npst = state["numpy"]
    np.random.set_state((npst["kind"], npst["keys"].numpy().astype(np.uint32), npst["pos"], npst["has_gauss"],  # noqa: NPY002
                         npst["cached"]))
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def _to_lists(value: Any) -> Any:
    return [_to_lists(v) for v in value] if isinstance(value, tuple | list) else value
