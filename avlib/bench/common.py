"""What the training benchmarks share: the run they measure and the child processes they measure it in."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from avlib import config, paths, schema


def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    """``--params FILE`` and ``--set KEY=VALUE``: the settings a benchmark measures."""
    parser.add_argument("--params", default=None, metavar="FILE", help="params file (default: params.yaml)")
    parser.add_argument("--set", action="append", default=None, metavar="KEY=VALUE", dest="overrides",
                        help="one params value for this benchmark, by its key path, e.g. algos.sac.batch_size=64 "
                             "(repeatable; VALUE is read as YAML)")


def params_flags(args: argparse.Namespace) -> list[str]:
    """The ``--params`` / ``--set`` flags that hand ``args``' settings on to a child process."""
    flags = ["--params", args.params] if args.params else []
    return flags + [part for item in args.overrides or [] for part in ("--set", item)]


def load_params(args: argparse.Namespace):
    """:class:`~avlib.config.Params` from ``--params`` (default ``params.yaml``, or the defaults outside a checkout)
    with each ``--set KEY=VALUE`` applied, then validated again, so a bad key or value is one line naming it."""
    import yaml

    params = config.load(args.params) if args.params or paths.PARAMS.exists() else config.Params()
    overrides = args.overrides or []
    if not overrides:
        return params
    data = yaml.safe_load(config.dump(params))
    for item in overrides:
        key, sep, text = item.partition("=")
        parts = key.split(".")
        if not sep or not all(parts):
            raise schema.ParamsError(f"--set {item!r}: write KEY=VALUE with a dotted key, e.g. algos.sac.batch_size=64")
        node = data
        for depth, part in enumerate(parts[:-1]):
            if not isinstance(node.setdefault(part, {}), dict):
                raise schema.ParamsError(f"--set {item!r}: {'.'.join(parts[:depth + 1])} is a value, not a section")
            node = node[part]
        node[parts[-1]] = schema.read_yaml(text, f"--set {item}")
    source = Path(args.params).name if args.params else paths.PARAMS.name
    return config.parse(data, f"{source} with --set {' '.join(overrides)}")


def bench_spec(args: argparse.Namespace, seed: int, episodes: int):
    """The :class:`~avlib.train.RunSpec` a benchmark measures: ``params.yaml`` (or ``--params``, or the defaults
    outside a checkout) with the command's ``--set``, ``--precision``, ``--trace`` and ``--env-kwargs`` applied."""
    from avlib.train import run_spec
    from avlib.train.envs import parse_env_kwargs

    params = load_params(args)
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
