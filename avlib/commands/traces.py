"""``avlib traces``: validate VISTA-format traces and record synthetic ones."""

from __future__ import annotations

import argparse
import re

from avlib import paths
from avlib.envs.vista.config import TraceRecording
from avlib.envs.vista.recorder import record_trace
from avlib.envs.vista.routes import load_route, trace_folders
from avlib.envs.vista.trace import Trace


def register(parser: argparse.ArgumentParser) -> None:
    """Add ``check`` and ``synth`` to ``parser``."""
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    check = sub.add_parser("check", help="validate trace folders and print a summary; exit 2 naming a broken file")
    check.add_argument("dirs", nargs="*", metavar="DIR",
                       help="trace folder(s) (default: every trace under data/traces, its synthetic/ and raw/)")
    check.set_defaults(func=_check)

    synth = sub.add_parser("synth", help="record a drive through a 3-D road world into a VISTA-format trace")
    synth.add_argument("out", metavar="OUT", help="trace folder to write (replaced if present)")
    synth.add_argument("--road", default="1", choices=["1", "2", "straight"], help="which road (default 1)")
    synth.add_argument("--reverse", action="store_true", help="drive the road in the opposite direction")
    synth.add_argument("--lighting", default="noon", choices=_lightings(),
                       help="lighting preset (dusk_glare: driving into a low sun, the paper's hard trace)")
    synth.add_argument("--seconds", type=float, default=60.0, help="length of the recording in s (default 60)")
    synth.add_argument("--size", type=_size, default=(400, 640), metavar="HxW", help="frame size (default 400x640)")
    synth.add_argument("--seed", type=int, default=0, help="seed of the human driver's noise (default 0)")
    synth.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    synth.set_defaults(func=_synth)


def _lightings() -> list[str]:
    import typing

    return list(typing.get_args(typing.get_type_hints(TraceRecording)["lighting"]))


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match or min(int(match[1]), int(match[2])) < 16:
        raise argparse.ArgumentTypeError(f"{text!r} is not a size HxW such as 400x640 (each side >= 16)")
    return int(match[1]), int(match[2])


def _check(args: argparse.Namespace) -> int:
    dirs = args.dirs or trace_folders(paths.TRACES)
    if not dirs:
        raise FileNotFoundError(f"no trace folders under {paths.TRACES}; record them with `dvc repro trace_prep`")
    for folder in dirs:
        load_route(folder, decode_frames=False)  # what train and bench env load: refuses a trace it cannot drive
        s = Trace.load(folder).summary()
        print(f"{s['path']}: ok — {s['frames']} frames at {s['size']}, {s['duration_s']:.2f} s, "
              f"{s['length_m']:.1f} m, {s['good_frames']} good frames in {s['segments']} segment(s)")
    return 0


def _synth(args: argparse.Namespace) -> int:
    import time

    road = "straight" if args.road == "straight" else int(args.road)
    start = time.perf_counter()
    out = record_trace(args.out, road=road, reverse=args.reverse, lighting=args.lighting, seconds=args.seconds,
                       size=args.size, seed=args.seed, fps=args.fps, progress=True)
    elapsed = time.perf_counter() - start

    s = Trace.load(out).summary()
    print(f"{out}: {s['frames']} frames at {s['size']} in {elapsed:.1f} s ({s['frames'] / elapsed:.1f} frames/s recorded), "
          f"{s['length_m']:.1f} m, {s['segments']} segment(s)")
    return 0
