"""``avlib bench sweep``: wall time of a profile's training matrix, serial, in parallel and on Ray.

Each executor trains the whole matrix from nothing in the profile's copy (``build/profile-<name>/``: its run
folders and checkpoints are deleted first; the traces are recorded once beforehand and not timed) through
``avlib sweep``. The rows go to ``sweep_wall.csv`` (appended) and ``sweep_wall.md``: wall seconds, the
machine's cores and load before the run, and a digest of every ``episodes.csv`` without its timing columns,
so the table also shows that the results did not depend on the executor (``same_results``: equal to the first
row of the same profile and stages).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from avlib import config, paths
from avlib.io import atomic_open, write_text

EXECUTORS = {
    "serial": ["--backend", "local", "--jobs", "1"],
    "parallel": ["--backend", "local"],
    "ray": ["--backend", "ray"],
}
"""The executors compared, as ``avlib sweep`` options (``parallel``: one trial per core)."""
COLUMNS = ["profile", "only", "executor", "cores", "load_before", "trials", "wall_s", "results_digest", "same_results"]
TIMING = ("wall_s", "train_s", "eval_s")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--profile", default="quick", help="the profile whose matrix is trained (default quick)")
    parser.add_argument("--executors", nargs="+", default=list(EXECUTORS), choices=list(EXECUTORS),
                        help="executors to time, in order (default: all)")
    parser.add_argument("--only", nargs="+", metavar="PATTERN", default=None,
                        help="time only these stages (avlib sweep --only), e.g. for a quick check")
    parser.add_argument("--out", default="bench", help="folder of sweep_wall.csv and sweep_wall.md (default bench)")


def run(args: argparse.Namespace) -> int:
    import pandas as pd

    from avlib.reproduce import child_env, dvc_repro, profile_copy

    root = paths.ROOT
    if args.profile == config.load(root / "params.yaml").profile:
        raise ValueError(f"--profile {args.profile}: that is params.yaml's own profile; timing it would delete the "
                         f"committed runs. Pick another (quick, smoke)")
    if "ray" in args.executors:
        from avlib.sweep import require_ray

        require_ray()
    copy = profile_copy(root, args.profile)
    if dvc_repro(copy, child_env(copy, 1), "trace_prep"):
        return 1
    out = Path(args.out)
    table = out / "sweep_wall.csv"
    rows = []
    for name in args.executors:
        for folder in ("data/runs", "data/checkpoints"):
            shutil.rmtree(copy / folder, ignore_errors=True)
        load = os.getloadavg()[0]
        print(f"bench sweep: {args.profile} profile, {name} ({' '.join(EXECUTORS[name])}) ...", flush=True)
        t0 = time.monotonic()
        only = ["--only", *args.only] if args.only else []
        code = subprocess.run([sys.executable, "-m", "avlib", "sweep", "--profile", args.profile, *EXECUTORS[name],
                               *only], cwd=root).returncode
        wall = time.monotonic() - t0
        if code:
            print(f"bench sweep: the {name} sweep failed (exit {code}); see the log above", file=sys.stderr)
            return code
        csvs = sorted((copy / "data/runs").glob("*/*/trial*/episodes.csv"))
        digest = hashlib.sha256()
        for csv in csvs:
            frame = pd.read_csv(csv).drop(columns=list(TIMING), errors="ignore")
            digest.update(str(csv.relative_to(copy)).encode() + frame.to_csv(index=False).encode())
        rows.append({"profile": args.profile, "only": " ".join(args.only or ["(all)"]), "executor": name,
                     "cores": os.cpu_count(), "load_before": round(load, 2),
                     "trials": len(csvs), "wall_s": round(wall, 1), "results_digest": digest.hexdigest()[:16]})
    frame = pd.DataFrame(rows, columns=COLUMNS)
    if table.is_file():
        frame = pd.concat([pd.read_csv(table), frame], ignore_index=True)
    first = frame.groupby(["profile", "only"])["results_digest"].transform("first")
    frame["same_results"] = frame["results_digest"] == first
    out.mkdir(parents=True, exist_ok=True)
    with atomic_open(table, "w") as fh:
        frame.to_csv(fh, index=False)
    write_text(out / "sweep_wall.md", _markdown(frame))
    print(_markdown(frame), end="")
    return 0


def _markdown(frame) -> str:
    lines = ["Wall time of a profile's whole training matrix from nothing, by executor (`avlib bench sweep`); "
             "`same results`: every episodes.csv (timing columns aside) equals those of the first row timed on the same "
             "stages.", "",
             "| profile | stages | executor | cores | load before | trials | wall | same results |",
             "|---|---|---|---|---|---|---|---|"]
    for r in frame.itertuples():
        lines.append(f"| {r.profile} | {r.only} | {r.executor} | {r.cores} | {r.load_before:g} | {r.trials} | "
                     f"{r.wall_s / 60:.1f} min | {'yes' if r.same_results else 'no'} |")
    return "\n".join(lines) + "\n"
