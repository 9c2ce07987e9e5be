"""``avlib reproduce`` (what ``make reproduce`` runs): the whole pipeline, training trials in parallel.

DVC runs one stage at a time, so on its own it leaves all cores but one idle for the days a paper-budget run
takes. This runner keeps DVC as the record of every stage and only schedules the training matrix itself:

1. ``dvc repro`` of the stages the training depends on (``trace_prep``);
2. every training stage that is out of date (per ``dvc status``), or up to date but holding a run that stopped
   before its budget while its checkpoint is here, runs through its own ``cmd`` from ``dvc.yaml``, as many at
   once as ``--jobs`` (default: one per core) with ``protocol.threads`` threads each, longest first. As DVC
   does, the stage's output folder is removed first; the checkpoint (``data/checkpoints``, not an output) is
   not, so a stage stopped at any point resumes. Each stage is recorded in ``dvc.lock`` as soon as it ends
   (:func:`avlib.lockfile.record`: ``dvc commit --force``). A slot the profile leaves unused gets its
   ``skipped.json`` from the runner directly (what its command would write, without a notebook per slot), all of
   them recorded at once before training starts;
3. ``dvc repro --single-item`` of the stages after the training (baselines, analysis, paper).

A committed run (tracked by git under ``data/runs``) is never replaced unless ``--restart`` names it: one that is
out of date with no checkpoint here is kept as it is, and the closing lines say how to train it again.

Before it starts it prints the plan with an estimated time per stage (:mod:`avlib.estimate`); while it runs, each
trial's progress lines (episodes done / total, latest evaluation return, ETA) appear prefixed by the stage name,
and the full log of every stage goes to ``data/logs/<stage>.log``. Ctrl-C stops every trial at its last
completed episode; running the command again resumes them.

``--profile quick`` (or ``smoke``) runs the pipeline in a copy of the project under ``build/profile-<name>/``,
so a small-budget run never replaces the committed paper-budget results.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

from avlib import paths
from avlib.executors import LocalExecutor, RayExecutor
from avlib.plan import Plan, TrainingStage, make_plan, selected, stages_after_training
from avlib.plan_text import describe, left_untrained
from avlib.profile_copy import profile_copy, run_in_profile_copy
from avlib.runner import Runner, child_env, dvc_repro

__all__ = ["Plan", "Runner", "TrainingStage", "child_env", "describe", "dvc_repro", "make_plan", "profile_copy",
           "reproduce", "run_in_profile_copy", "selected", "train_matrix"]
"""Re-exported: the plan, its text, the runner and the profile copy live in modules of their own."""

PAPER_STAGES = ("analysis", "paper")
"""What ``--no-training`` rebuilds: the tables, figures and README from the runs in ``data/runs``."""


def train_matrix(root: Path, make_executor: Callable[[], LocalExecutor | RayExecutor], only: list[str] | None,
                 plan_only: bool, restart: list[str] | None = None) -> int | None:
    """Steps 1 and 2 of the module docstring: record the traces, print the plan, train its stages with the
    executor ``make_executor`` gives (recording each in ``dvc.lock``). Returns an exit status to stop with
    (a failure or an interruption, or ``plan_only``), or ``None`` when every planned stage trained. ``restart``:
    the stages to train from the start whatever their state (:func:`avlib.plan.make_plan`)."""
    from avlib import config

    params = config.load(root / "params.yaml")
    if not plan_only and dvc_repro(root, child_env(root, params.protocol.threads), "trace_prep"):
        return 1
    executor = make_executor()
    try:
        plan = make_plan(root, executor.parallel, only, restart)  # after trace_prep: new traces may put stages out of date
        for line in describe(plan, rest=not only):
            print(line, flush=True)
        if plan_only:
            if not (root / "data" / "traces" / "synthetic").is_dir():
                print("note: the traces are not recorded here yet (trace_prep), so every VISTA stage shows as out of "
                      "date; make reproduce records them first, and stages whose runs are committed are then up to "
                      "date", flush=True)
            return 0
        runner = Runner(root, plan, params.protocol.threads, executor)
        failed = runner.train_all()
    finally:
        executor.close()
    for line in left_untrained(plan):
        print(line, flush=True)
    if runner.interrupted:
        print(f"{len(runner.interrupted)} training stages interrupted ({', '.join(runner.interrupted)}): their "
              f"checkpoints hold their last completed episode; run the same command again to resume them.",
              file=sys.stderr)
    if failed:
        print(f"{len(failed)} training stages failed ({', '.join(failed)}); the rest are recorded. Fix the cause "
              f"(see data/logs) and run again: finished stages are not rerun.", file=sys.stderr)
    return 1 if failed or runner.interrupted else None


def reproduce(root: Path | None = None, jobs: int | None = None, profile: str | None = None,
              plan_only: bool = False, training: bool = True, only: list[str] | None = None,
              restart: list[str] | None = None) -> int:
    """Run the whole pipeline (see the module docstring); returns the exit status.

    ``only`` (shell-style patterns, see :func:`selected`) trains just the stages it picks and then stops: the
    paper is not rebuilt from a partly trained matrix (``make paper`` does that from whatever runs exist).

    ``restart`` (same patterns) names the stages that train from the start whatever their state: without it a
    committed run is never replaced.

    ``training=False`` (``make paper``) trains nothing: it rebuilds only the analysis and ``paper/`` from the runs
    already in ``data/runs`` (committed or local), whatever state the training stages are in.
    """
    from avlib import config

    root = Path(root or paths.ROOT)
    env = child_env(root, config.load(root / "params.yaml").protocol.threads)
    if not training:
        return dvc_repro(root, env, "--single-item", *PAPER_STAGES)
    argv = ["reproduce", *(["--jobs", str(jobs)] if jobs else []), *(["--plan"] if plan_only else []),
            *(["--only", *only] if only else []), *(["--restart", *restart] if restart else [])]
    forwarded = run_in_profile_copy(root, profile, argv)
    if forwarded is not None:
        return forwarded
    code = train_matrix(root, lambda: LocalExecutor(jobs or os.cpu_count() or 1), only, plan_only, restart)
    if code is not None:
        return code
    if only:
        print("trained the stages --only picked; the paper is not rebuilt (make paper does, from the runs in "
              "data/runs)", flush=True)
        return 0
    # Only the stages after the training, each on its own: a plain `dvc repro` would train the kept runs.
    return dvc_repro(root, env, "--single-item", *stages_after_training(root))
