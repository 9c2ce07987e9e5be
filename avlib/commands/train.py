"""``avlib train``: one (env, algorithm, model, seed) run by the paper's Algorithm 1."""

from __future__ import annotations

import argparse
import contextlib
import shlex
import sys
from pathlib import Path

from avlib import config
from avlib.models.config import PRECISIONS
from avlib.rollout import checkpoint_file
from avlib.schema import check_field


def register(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``avlib train`` to ``parser``."""

    parser.add_argument("--env", required=True,
                        help="Gymnasium id, e.g. avlib/VistaLaneObstacle-v0; module:Id imports module (your own "
                             "environment) from the Python path, the working directory included under python -m")
    parser.add_argument("--algo", required=True, help="reinforce, a2c, ppo (on-policy), sac, td3 or ddpg (off-policy)")
    parser.add_argument("--model", required=True, help="a registered network: cnn, vit, resnet50, cnn_authors, vit_authors")
    parser.add_argument("--seed", type=int, required=True, help="the run's seed")
    parser.add_argument("--episodes", type=int, default=None, help="training episodes (default: the profile's budget)")
    parser.add_argument("--out", required=True, help="run folder (episodes.csv, run.json, checkpoint.pt)")
    parser.add_argument("--trace", action="append", default=None, metavar="DIR",
                        help="VISTA trace folder (repeatable; default the hard trace of params.yaml)")
    parser.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"), help="training device")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    parser.add_argument("--params", default=None, metavar="FILE", help="params file (default: params.yaml)")
    parser.add_argument("--profile", default=None, help="override the params file's profile")
    parser.add_argument("--suite", default=None,
                        help="train under this suite's settings of params.yaml (its overrides, budget and learning "
                             "rates; e.g. vista: the authors' protocol); default: the top-level settings")
    parser.add_argument("--lr", type=float, default=None, help="learning rate (default: params.yaml experiments)")
    parser.add_argument("--env-kwargs", default=None, metavar="JSON",
                        help="extra gymnasium.make arguments as a JSON object, e.g. '{\"height\": 64}'")
    parser.add_argument("--precision", default=None, choices=PRECISIONS,
                        help="override params.yaml models.precision (bf16: the encoder under bfloat16 autocast)")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    check_options(args)
    if args.resume and not Path(args.out).is_dir():
        raise FileNotFoundError(f"{args.out}: no such run folder to resume; check --out, or drop --resume to start "
                                f"a new run there")
    params = config.load(args.params, profile=args.profile)
    if args.precision:
        params.models.precision = args.precision
    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    from avlib.train import run_spec, train
    from avlib.train.envs import parse_env_kwargs
    from avlib.train.loop import TrainingInterrupted
    from avlib.train.weights import export_checkpoint

    episodes = args.episodes
    if args.suite is not None:
        params = params.for_suite(args.suite)
        episodes = episodes or params.episodes(args.suite)
    spec = run_spec(params, args.env, args.algo, args.model, args.seed, episodes=episodes, traces=args.trace,
                    lr=args.lr, env_kwargs=parse_env_kwargs(args.env_kwargs), suite=args.suite)
    fresh = not Path(args.out).exists()
    try:
        csv_path = train(spec, args.out, device=args.device, resume=args.resume, progress=not args.no_progress)
    except TrainingInterrupted as exc:
        raise TrainingInterrupted(f"{exc}; resume with: {resume_command(sys.argv[1:])}") from None
    except BaseException:
        if fresh:  # a run refused before its first write leaves no empty folder behind
            with contextlib.suppress(OSError):
                Path(args.out).rmdir()
        raise
    shipped = export_checkpoint(checkpoint_file(args.out), Path(args.out))
    print(f"wrote {csv_path}" + (f" and {shipped}" if shipped else ""))
    return 0


OPTION_RANGES = {"seed": ("Profile", "seeds"), "lr": ("Experiment", "lr"), "threads": ("Protocol", "threads")}
"""Options that take the range of a params.yaml field (``config.<class>.<field>``)."""


def check_options(args: argparse.Namespace) -> None:
    """Refuse an option outside the range params.yaml allows for it, before anything is set up.

    Raises:
        ParamsError: one line naming the option, its value and the range.
    """
    for option, (cls, field) in OPTION_RANGES.items():
        value = getattr(args, option)
        if value is not None:
            check_field(getattr(config, cls), field, value, f"--{option}")


def resume_command(argv: list[str]) -> str:
    """The shell command that continues the run ``avlib <argv>`` started (``argv`` with ``--resume``)."""
    return shlex.join(["avlib", *argv, *([] if "--resume" in argv else ["--resume"])])
