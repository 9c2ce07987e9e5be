"""``avlib reproduce`` (what ``make reproduce`` runs): the whole pipeline, training trials in parallel.

DVC runs one stage at a time, so on its own it leaves all cores but one idle for the days a paper-budget run
takes. This runner keeps DVC as the record of every stage and only schedules the training matrix itself:

0. the plan, from ``dvc.yaml``, ``dvc status`` and the run folders (:mod:`avlib.plan`; the traces are not needed
   to plan), with an estimate per stage, the total, and what this machine is (:mod:`avlib.plan_text`). A stage
   longer than a day of this machine (or without a measurement) trains only with ``--yes``;
1. ``dvc repro`` of the stages the training depends on (``trace_prep``), its output in ``data/logs/trace_prep.log``;
2. every training stage that is out of date (per ``dvc status``), or up to date but holding a run that stopped
   before its budget while its checkpoint is here, runs through its own ``cmd`` from ``dvc.yaml``, as many at
   once as ``--jobs`` (default: one per core) with ``protocol.threads`` threads each, longest first. As DVC
   does, the stage's output folder is removed first; the checkpoint (``data/checkpoints``, not an output) is
   not, so a stage stopped at any point resumes. Each stage is recorded in ``dvc.lock`` as soon as it ends
   (:func:`avlib.lockfile.record`: ``dvc commit --force``). A slot the profile leaves unused gets its
   ``skipped.json`` from the runner directly (what its command would write, without a notebook per slot), all of
   them recorded at once before training starts;
3. ``dvc repro --single-item`` of the stages after the training (baselines, analysis, paper), its output in
   ``data/logs/paper.log`` (the console shows a summary of each notebook).

A committed run (tracked by git under ``data/runs``) is never replaced unless ``--restart`` names it: one that is
out of date with no checkpoint here is kept as it is. The closing lines list what was left untrained (kept, or
waiting for ``--yes``) and the command that trains it.

While it runs, each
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

from avlib import config, lockfile, paths
from avlib.executors import LocalExecutor, RayExecutor
from avlib.folders import TMP_SUFFIX, sweep_temporaries
from avlib.notebook_tidy import is_summary
from avlib.plan import UPSTREAM, Plan, TrainingStage, make_plan, selected, stages_after_training
from avlib.plan_text import describe, left_untrained
from avlib.profile_copy import profile_copy, run_in_profile_copy
from avlib.runner import Runner, child_env, dvc_repro

__all__ = ["Plan", "Runner", "TrainingStage", "child_env", "describe", "dvc_repro", "make_plan", "profile_copy",
           "reproduce", "run_in_profile_copy", "selected", "train_matrix"]
"""Re-exported: the plan, its text, the runner and the profile copy live in modules of their own."""

PAPER_STAGES = ("analysis", "paper")
"""What ``--no-training`` rebuilds: the tables, figures and README from the runs in ``data/runs``."""


TRACE_LOG = Path("data/logs/trace_prep.log")
"""Where the trace stage's output goes (the console shows one line for it)."""
PAPER_LOG = Path("data/logs/paper.log")
"""Where the output of the stages after the training goes (the console shows a summary of each notebook)."""


def record_traces(root: Path, env: dict[str, str]) -> int:
    """Step 1: ``dvc repro`` of the :data:`~avlib.plan.UPSTREAM` stages (:func:`logged_repro`); returns the exit
    status."""
    return logged_repro(root, env, list(UPSTREAM), "recording the traces", TRACE_LOG, [Path("data/traces")])


def logged_repro(root: Path, env: dict[str, str], args: list[str], doing: str, log: Path, written: list[Path]) -> int:
    """``dvc repro ARGS`` with its output in ``log`` and one line on the console (then the summaries of the notebooks
    it ran, :mod:`avlib.notebook_tidy`); returns the exit status. Ctrl-C stops it with nothing half-written left:
    DVC lets go of its lock, and the temporary folders of the processes it stopped are removed under ``written``."""
    print(f"{doing} ({' '.join(a for a in args if not a.startswith('-'))}; log: {log}) ...", flush=True)
    try:
        code = dvc_repro(root, env, *args, log=root / log)
    except KeyboardInterrupt:
        for folder in written:
            remove_abandoned_temporaries(root / folder)
        raise KeyboardInterrupt(f"stopped while {doing}; nothing half-written is kept (log: {log}): run the same "
                                f"command again") from None
    for line in (root / log).read_text(errors="replace").splitlines():
        if is_summary(line):
            print(line, flush=True)
    if code:
        print(f"{doing} failed (exit {code}): see {log}", file=sys.stderr, flush=True)
    return code


def rebuild_paper(root: Path, env: dict[str, str], stages: list[str]) -> int:
    """``dvc repro --single-item STAGES`` (the stages after the training), logged (:func:`logged_repro`)."""
    return logged_repro(root, env, ["--single-item", *stages], "building the analysis and paper/", PAPER_LOG,
                        [Path("data/analysis"), Path("paper")])


def remove_abandoned_temporaries(folder: Path) -> None:
    """Remove the temporary folders (``.<name>.<pid>.<random>.tmp``, :mod:`avlib.folders`) under ``folder`` whose
    process is gone."""
    for entry in sorted(folder.rglob(f".*{TMP_SUFFIX}")) if folder.is_dir() else []:
        parts = entry.name[1:].rsplit(".", 3)
        if entry.is_dir() and len(parts) == 4:
            sweep_temporaries(entry.parent, parts[0])


def train_matrix(root: Path, make_executor: Callable[[], LocalExecutor | RayExecutor], only: list[str] | None,
                 plan_only: bool, restart: list[str] | None = None, yes: bool = False,
                 then: Callable[[], int] | None = None) -> int | None:
    """Print the plan, then steps 1 and 2 of the module docstring: record the traces, train the plan's stages with
    the executor ``make_executor`` gives (recording each in ``dvc.lock``). Returns an exit status to stop with
    (a failure or an interruption, or ``plan_only``), or ``None`` when every planned stage trained (or was left
    untrained as the plan said: kept, or held for ``yes``). ``restart``: the stages to train from the start
    whatever their state; ``yes``: train the stages longer than a day here too (:func:`avlib.plan.make_plan`).
    ``then`` (step 3) runs once every planned stage trained and none was left to another process, before the
    closing lines; a non-zero exit status of it is returned."""
    params = config.load(root / "params.yaml")
    lockfile.check(root)
    executor = make_executor()
    try:
        plan = make_plan(root, executor.parallel, only, restart, yes)  # traces are not needed to plan
        for line in describe(plan, rest=not only):
            print(line, flush=True)
        if plan_only:
            return 0
        if record_traces(root, child_env(root, params.protocol.threads)):
            return 1
        recorded = make_plan(root, executor.parallel, only, restart, yes)
        if _names(recorded) != _names(plan):  # traces that differ from the recorded ones put stages out of date
            print("the traces recorded here change the plan:", flush=True)
            for line in describe(recorded, rest=not only):
                print(line, flush=True)
        plan = recorded
        runner = Runner(root, plan, params.protocol.threads, executor)
        failed = runner.train_all()
    finally:
        executor.close()
    # paper/ reads the stages another process trains, which DVC refuses while that process writes them
    code = then() if then is not None and not failed and not runner.interrupted and not plan.busy else 0
    for line in left_untrained(plan):
        print(line, flush=True)
    if code:
        return code
    if runner.interrupted:
        print(f"{len(runner.interrupted)} training stages interrupted ({', '.join(runner.interrupted)}): their "
              f"checkpoints hold their last completed episode; run the same command again to resume them.",
              file=sys.stderr)
    if failed:
        print(f"{len(failed)} training stages failed ({', '.join(failed)}); the rest are recorded. Fix the cause "
              f"(see data/logs) and run again: finished stages are not rerun.", file=sys.stderr)
    return 1 if failed or runner.interrupted else None


def _names(plan: Plan) -> tuple[list[str], ...]:
    return tuple([s.name for s in group] for group in (plan.training, plan.held, plan.kept))


def reproduce(root: Path | None = None, jobs: int | None = None, profile: str | None = None,
              plan_only: bool = False, training: bool = True, only: list[str] | None = None,
              restart: list[str] | None = None, yes: bool = False) -> int:
    """Run the whole pipeline (see the module docstring); returns the exit status.

    ``only`` (shell-style patterns, see :func:`selected`) trains just the stages it picks and then stops: the
    paper is not rebuilt from a partly trained matrix (``make paper`` does that from whatever runs exist).

    ``restart`` (same patterns) names the stages that train from the start whatever their state: without it a
    committed run is never replaced. ``yes`` trains the stages longer than a day of this machine (or without a
    measurement) too; without it they are left untrained and listed at the end, and ``paper/`` is built from the
    runs there are.

    ``training=False`` (``make paper``) trains nothing: it rebuilds only the analysis and ``paper/`` from the runs
    already in ``data/runs`` (committed or local), whatever state the training stages are in.
    """
    root = Path(root or paths.ROOT)
    env = child_env(root, config.load(root / "params.yaml").protocol.threads)
    if not training:
        lockfile.check(root)
        return rebuild_paper(root, env, list(PAPER_STAGES))
    argv = ["reproduce", *(["--jobs", str(jobs)] if jobs else []), *(["--plan"] if plan_only else []),
            *(["--only", *only] if only else []), *(["--restart", *restart] if restart else []),
            *(["--yes"] if yes else [])]
    forwarded = run_in_profile_copy(root, profile, argv)
    if forwarded is not None:
        return forwarded

    def after_training() -> int:
        if only:
            print("trained the stages --only picked; the paper is not rebuilt (make paper does, from the runs in "
                  "data/runs)", flush=True)
            return 0
        # Only the stages after the training, each on its own: a plain `dvc repro` would train the kept runs.
        return rebuild_paper(root, env, stages_after_training(root))

    code = train_matrix(root, lambda: LocalExecutor(jobs or os.cpu_count() or 1), only, plan_only, restart, yes,
                        then=after_training)
    return 0 if code is None else code
