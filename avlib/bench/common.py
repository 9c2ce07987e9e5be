"""What the training benchmarks share: the run they measure and the child processes they measure it in."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable
from typing import Any


def bench_spec(args: argparse.Namespace, seed: int, episodes: int):
    """The :class:`~avlib.train.RunSpec` a benchmark measures: ``params.yaml`` (or ``--params``, or the defaults
    outside a checkout) with the command's ``--precision``, ``--trace`` and ``--env-kwargs`` applied."""
    from avlib import config, paths
    from avlib.train import run_spec
    from avlib.train.envs import parse_env_kwargs

    params = config.load(args.params) if args.params or paths.PARAMS.exists() else config.Params()
    if getattr(args, "precision", None):
        params.models.precision = args.precision
    return run_spec(params, args.env, args.algo, args.model, seed, episodes=episodes, traces=args.trace,
                    env_kwargs=parse_env_kwargs(args.env_kwargs))


def child_command(module: str) -> list[str]:
    """A fresh interpreter running ``module``'s ``add_arguments`` + ``run`` (not the whole CLI), so each measurement
    has its own process: its own peak memory, no state left by the previous one."""
    code = (f"import argparse, sys; import {module} as m; p = argparse.ArgumentParser(); m.add_arguments(p); "
            "raise SystemExit(m.run(p.parse_args(sys.argv[1:])))")
    return [sys.executable, "-c", code]


def optional_flags(pairs: Iterable[tuple[str, Any]], traces: list[str] | None) -> list[str]:
    """``--flag value`` for each pair whose value is set, then ``--trace DIR`` for each trace."""
    out = [part for flag, value in pairs if value is not None for part in (flag, str(value))]
    return out + [part for trace in traces or [] for part in ("--trace", trace)]


def fmt_rate(value: Any) -> str:
    """A rate (steps/s) with one decimal, or three significant digits below 1 (an off-policy step on a CPU takes
    seconds); ``""`` for a missing value."""
    try:
        rate = float(value)
    except (TypeError, ValueError):
        return ""
    return f"{rate:.1f}" if abs(rate) >= 1 else f"{rate:.3g}"
