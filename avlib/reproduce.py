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
3. ``dvc repro`` of the rest (baselines, analysis, paper), which finds the training stages up to date.

Before it starts it prints the plan with an estimated time per stage (:mod:`avlib.estimate`); while it runs, each
trial's progress lines (episodes done / total, latest evaluation return, ETA) appear prefixed by the stage name,
and the full log of every stage goes to ``data/logs/<stage>.log``. Ctrl-C stops every trial at its last
completed episode; running the command again resumes them.

``--profile quick`` (or ``smoke``) runs the pipeline in a copy of the project under ``build/profile-<name>/``,
so a small-budget run never replaces the committed paper-budget results.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from avlib import config, console, lockfile, paths, stage_lock, stage_patterns
from avlib.estimate import Estimate, estimate
from avlib.executors import STARTED, LocalExecutor, RayExecutor
from avlib.stages.train import write_skipped
from avlib.train.loop import format_duration

if TYPE_CHECKING:
    from avlib.config import Params

PROGRESS = re.compile(r": episode \d+/\d+")
"""A trainer's progress line (:func:`avlib.train.loop.progress_line`)."""
CPU_WARNING_HOURS = 2.0
"""Above this many hours of planned training on a machine without CUDA, the plan says how to pick ``quick``."""


@dataclass
class TrainingStage:
    """One training stage that will run: its DVC address, commands, run folder, why it runs and how long."""

    name: str
    cmd: list[str]
    out: Path
    suite: str
    config: str
    trial: int
    """The trial slot: ``out`` is ``data/runs/<suite>/<config>/trial<trial>``."""
    reason: str
    episodes_left: int
    estimate: Estimate
    unused: bool = False
    """A slot the active profile leaves unused: the runner writes its ``skipped.json`` itself, without the notebook."""

    @property
    def seconds(self) -> float | None:
        """Estimated seconds for the episodes it has left."""
        return self.estimate.seconds(self.episodes_left)


@dataclass
class Plan:
    """What :func:`run` will do."""

    training: list[TrainingStage]
    up_to_date: int
    params: Params
    """``params.yaml`` as the plan read it, its profile applied."""
    jobs: int
    device: str

    @property
    def profile(self) -> str:
        return self.params.profile

    def training_seconds(self) -> float | None:
        """Estimated one-core seconds of all planned training (``None`` if any stage has no estimate)."""
        times = [s.seconds for s in self.training]
        return None if any(t is None for t in times) else float(sum(times))  # type: ignore[arg-type]


def dvc_repro(root: Path, env: dict[str, str], *args: str) -> int:
    """``dvc repro ARGS`` in ``root``, its output in ``data/logs/dvc-repro.log`` and on the console without
    papermill's tracebacks (:mod:`avlib.console`); returns the exit status."""
    return console.run_shown([*_dvc(), "repro", *args], root, env, root / "data" / "logs" / "dvc-repro.log")


def _dvc() -> list[str]:
    return [str(Path(sys.executable).with_name("dvc"))]


def child_env(root: Path, threads: int) -> dict[str, str]:
    """The environment stages run in: this venv first on ``PATH`` (papermill, dvc), one thread per BLAS/OpenMP
    pool, the project root, and a fixed hash seed."""
    env = dict(os.environ)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[var] = str(threads)
    env["AVLIB_ROOT"] = str(root)
    env["PYTHONHASHSEED"] = "0"
    return env


def _run_status(out: Path) -> tuple[str | None, int]:
    """``(status, episodes_done)`` of the run folder's ``run.json`` (``(None, 0)`` when absent or unreadable)."""
    try:
        meta = json.loads((out / "run.json").read_text())
        return str(meta.get("status")), int(meta.get("episodes_done", 0))
    except (OSError, ValueError, TypeError):
        return None, 0


def selected(stage_name: str, run: str, only: list[str] | None) -> bool:
    """Whether ``--only`` patterns (shell-style) pick a training stage, by its DVC name
    (``train@exp1-2``) or its run (``vista/a2c-cnn/trial2``); no patterns pick every stage."""
    return not only or any(stage_patterns.picks(p, stage_name, run) for p in only)


def make_plan(root: Path, jobs: int | None = None, only: list[str] | None = None) -> Plan:
    """Read ``dvc.yaml``, ``dvc status`` and the run folders: the training stages to run and their estimates
    (only those ``only`` selects, see :func:`selected`)."""
    import torch
    from dvc.repo import Repo

    params = config.load(root / "params.yaml")
    device = "cuda" if torch.cuda.is_available() else "cpu"
    runs_dir = root / "data" / "runs"
    with Repo(str(root)) as repo:
        stages = list(repo.index.stages)
        changed = repo.status()
    training, current, every = [], 0, []
    for stage in stages:
        outs = [Path(o.def_path) for o in stage.outs]
        if len(outs) != 1 or outs[0].parts[:2] != ("data", "runs") or len(outs[0].parts) != 5:
            continue  # not a training stage: data/runs/<suite>/<config>/trial<k>
        _, _, suite, cfg, slot = outs[0].parts
        every.append((stage.addressing, f"{suite}/{cfg}/{slot}"))
        if not selected(stage.addressing, f"{suite}/{cfg}/{slot}", only):
            continue
        out = root / outs[0]
        status, done = _run_status(out)
        has_ckpt = paths.pipeline_checkpoint(out, root).is_file()
        trial = int(slot.removeprefix("trial"))
        unused_slot = params.seed_of_run(suite, trial) is None
        if stage.addressing in changed:
            reason = "out of date"
            if has_ckpt and done:
                reason += f"; resumes from its checkpoint (episode {done})"
            elif done:
                reason += f"; no checkpoint here: trains from the start, replacing the {done} episodes in its folder"
        elif status not in (None, "complete") and has_ckpt and not unused_slot:
            reason = f"{status} at episode {done}; resumes from its checkpoint"
        else:
            current += 1
            continue
        algo, model = cfg.split("-", 1)
        env_id = params.suite_env(suite)[0]
        if unused_slot:
            left, reason = 0, "a slot this profile leaves unused (writes skipped.json)"
            est = Estimate(0.0, "nothing to train")
        else:
            left = params.episodes(suite) - (done if has_ckpt else 0)
            est = estimate(runs_dir, suite, env_id, algo, model, params.models.precision, device,
                           params.budget.max_episode_steps, params.assumed_steps(suite))
        cmds = stage.cmd if isinstance(stage.cmd, list) else [stage.cmd]
        training.append(TrainingStage(stage.addressing, cmds, out, suite, cfg, trial, reason, max(left, 0), est,
                                      unused_slot))
    stage_patterns.require_matches(only, every)
    training.sort(key=lambda s: -(s.seconds or 0.0))  # longest first: the last stages to start are the short ones
    return Plan(training, current, params, jobs or os.cpu_count() or 1, device)


def describe(plan: Plan, rest: bool = True) -> list[str]:
    """The plan as console lines: one per training stage, then the totals (and, on a CPU, how to go smaller);
    ``rest``: the baselines, analysis and paper stages follow the training."""
    lines = [f"profile {plan.profile}: {len(plan.training)} training stages to run, {plan.up_to_date} up to date; "
             f"{plan.jobs} at once on {plan.device}"]
    for s in plan.training:
        eta = format_duration(s.seconds) if s.seconds is not None else "?"
        lines.append(f"  {s.name:<30} {s.suite}/{s.config} {s.out.name}: {s.episodes_left} episodes, ~{eta} "
                     f"({s.estimate.source}); {s.reason}")
    total = plan.training_seconds()
    if plan.training and total is not None:
        wall = max(total / plan.jobs, max(s.seconds or 0.0 for s in plan.training))
        lines.append(f"training: ~{format_duration(total)} of one core, ~{format_duration(wall)} on {plan.jobs} "
                     f"parallel jobs" + ("; then baselines, analysis and paper" if rest else ""))
        if plan.device == "cpu" and wall > CPU_WARNING_HOURS * 3600 and plan.profile == "paper":
            lines.append(f"no GPU here: the paper profile will take ~{format_duration(wall)}. Every table and figure "
                         f"on a small budget: make reproduce PROFILE=quick (minutes; runs in build/profile-quick)")
    return lines


def follow(stage: TrainingStage, log: Path, done: threading.Event, say: Callable[[str], None],
           on_start: Callable[[], None] | None = None) -> None:
    """Print the progress lines of ``stage``'s log (which its trial appends to, wherever it runs) until ``done``;
    call ``on_start`` when the log says the trial started (on a queueing executor, long after its submission)."""
    pos, shown = 0, console.Shown()
    while True:
        finished = done.wait(0.5)
        try:
            with log.open() as fh:
                fh.seek(pos)
                chunk = fh.read()
                pos = fh.tell()
        except OSError:
            chunk = ""
        for line in chunk.splitlines():
            text = line.rstrip().split(" - ", 1)[-1]
            if shown(text) and (PROGRESS.search(text) or any(k in text for k in SHOWN)):  # no traceback frames
                say(f"[{stage.name}] {text}")
            if on_start is not None and text.startswith(STARTED):
                on_start()
        if finished:
            return


SHOWN = ("Error", "Moved it to", "resumed from", STARTED, "Ray gave up")
"""Besides progress lines, the log lines the console shows."""


class Runner:
    """Runs a :class:`Plan`'s training stages through an executor (:mod:`avlib.executors`), records each in
    ``dvc.lock`` as soon as it ends."""

    def __init__(self, root: Path, plan: Plan, threads: int, executor: LocalExecutor | RayExecutor | None = None
                 ) -> None:
        self.root, self.plan, self.env = root, plan, child_env(root, threads)
        self.executor = executor or LocalExecutor(plan.jobs)
        self.lock = threading.Lock()
        self.logs = root / "data" / "logs"
        self.began: dict[str, float] = {}
        """When each trial's log first said it started (its first attempt, on a retrying executor)."""
        self.interrupted: list[str] = []
        """The stages that stopped at a completed episode (``run.json`` says ``interrupted``), not failed."""

    def say(self, text: str) -> None:
        with self.lock:
            print(text, flush=True)

    def _train(self, stage: TrainingStage) -> int:
        try:
            with stage_lock.held(self.root, [stage.out]):  # no `dvc repro` of this stage meanwhile
                return self._train_held(stage)
        except stage_lock.StageBusy as exc:
            self.say(f"[{stage.name}] {exc}")
            return 1

    def _train_held(self, stage: TrainingStage) -> int:
        self.logs.mkdir(parents=True, exist_ok=True)
        log = self.logs / f"{stage.name}.log"
        log.write_text("")
        done = threading.Event()
        began = lambda: self.began.setdefault(stage.name, time.monotonic())  # noqa: E731
        shower = threading.Thread(target=follow, args=(stage, log, done, self.say, began), daemon=True)
        shower.start()
        try:
            return self.executor.run(self.root, stage.name, stage.cmd, stage.out.relative_to(self.root), self.env,
                                     log)
        finally:
            done.set()
            shower.join()

    def mark_unused(self, stages: list[TrainingStage]) -> list[str]:
        """Write the unused slots' ``skipped.json`` (what their stage command would write, without starting a
        notebook each) and record them in ``dvc.lock`` at once; returns those not recorded."""
        if not stages:
            return []

        for stage in stages:
            shutil.rmtree(stage.out, ignore_errors=True)  # as for every stage, the output folder goes first
            stage.out.mkdir(parents=True)
            write_skipped(self.plan.params, stage.suite, stage.trial, stage.out)
        names = [stage.name for stage in stages]
        try:
            lockfile.record(self.root, names)
        except lockfile.RecordError as exc:
            self.say(f"{len(names)} unused slots marked, but recording them in dvc.lock failed ({exc}): record them "
                     f"with `dvc commit {' '.join(names)}`")
            return names
        for name in names:
            self.say(f"[{name}] a slot this profile leaves unused: skipped.json written, recorded in dvc.lock")
        return []

    def train_all(self) -> list[str]:
        """Run the planned training stages (as many at once as the executor takes); returns those that failed
        (those interrupted on their own go to :attr:`interrupted`)."""
        failed = self.mark_unused([stage for stage in self.plan.training if stage.unused])
        todo = [stage for stage in self.plan.training if not stage.unused]
        total = len(todo)
        done, started = 0, time.monotonic()
        slots = min(self.executor.slots, max(len(todo), 1))
        if todo:
            self.say(f"training {len(todo)} stages: {self.executor.describe()}")
        with ThreadPoolExecutor(max_workers=slots) as pool:
            running: dict[Future, tuple[TrainingStage, float]] = {}
            try:
                while todo or running:
                    while todo and len(running) < slots:
                        stage = todo.pop(0)
                        verb = "submitted" if self.executor.slots > self.executor.parallel else "started"
                        self.say(f"[{stage.name}] {verb}: {stage.suite}/{stage.config} {stage.out.name} ({stage.reason})")
                        running[pool.submit(self._train, stage)] = (stage, time.monotonic())
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in finished:
                        stage, t0 = running.pop(future)
                        code = future.result()
                        done += 1
                        took = format_duration(time.monotonic() - self.began.get(stage.name, t0))
                        if code == 0:
                            try:
                                lockfile.record(self.root, [stage.name])
                            except lockfile.RecordError as exc:
                                failed.append(stage.name)
                                self.say(f"[{stage.name}] trained, but recording it in dvc.lock failed ({exc}); its "
                                         f"run folder is complete: record it with `dvc commit {stage.name}`")
                                continue
                            so_far = format_duration(time.monotonic() - started)
                            self.say(f"[{stage.name}] finished in {took}, recorded in dvc.lock "
                                     f"({done}/{total} done, {so_far} so far)")
                            continue
                        status, at = _run_status(stage.out)  # the folder went first: this run.json is this sitting's
                        if status == "interrupted":  # a SIGINT to the trial alone, or its machine stopping it
                            self.interrupted.append(stage.name)
                            self.say(f"[{stage.name}] interrupted at episode {at} after {took}; its checkpoint is "
                                     f"kept: run the same command again to resume it")
                        else:
                            failed.append(stage.name)
                            self.say(f"[{stage.name}] FAILED (exit {code}) after {took}; log: "
                                     f"{(self.logs / (stage.name + '.log')).relative_to(self.root)}")
            except KeyboardInterrupt:
                self.say("stopping: every trial checkpoints its last completed episode ...")
                self.executor.interrupt()
                raise KeyboardInterrupt("stopped; the checkpoints are kept: run the same command again to resume") from None
        return failed


def profile_copy(root: Path, profile: str) -> Path:
    """``build/profile-<profile>/``: the project's source (tracked and untracked-but-not-ignored files, no
    ``data/`` or ``paper/``) with ``params.yaml`` set to ``profile``, as a git repository DVC can run in.

    Its outputs persist between calls; sources are refreshed each time.
    """
    copy = root / "build" / f"profile-{profile}"
    listed = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=root, capture_output=True,
                            check=True).stdout.decode().split("\0")
    for name in filter(None, listed):
        src = root / name
        if not src.is_file() or name.split("/", 1)[0] in ("data", "paper") or name == "dvc.lock":
            continue
        dst = copy / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        if not dst.exists() or dst.read_bytes() != src.read_bytes():
            shutil.copy2(src, dst)
    params = copy / "params.yaml"
    text, count = re.subn(r"(?m)^profile: *\S+", f"profile: {profile}", params.read_text())
    if not count:
        raise ValueError(f"{root / 'params.yaml'}: has no top-level 'profile:' line to set")
    params.write_text(text)
    if not (copy / ".git").exists():
        git = ["git", "-c", "user.name=avlib", "-c", "user.email=avlib@localhost"]
        for cmd in (["init", "-q"], ["add", "-A"], ["commit", "-q", "-m", f"profile {profile}"]):
            subprocess.run([*git, *cmd], cwd=copy, check=True, capture_output=True)
    return copy


PAPER_STAGES = ("analysis", "paper")
"""What ``--no-training`` rebuilds: the tables, figures and README from the runs in ``data/runs``."""


def run_in_profile_copy(root: Path, profile: str | None, argv: list[str]) -> int | None:
    """If ``profile`` is not ``root``'s own, run ``avlib ARGV`` in its copy (:func:`profile_copy`) and return the
    exit status; else ``None`` (the caller goes on here)."""

    if not profile or profile == config.load(root / "params.yaml").profile:
        return None
    config.load(root / "params.yaml", profile=profile)  # an unknown profile: one line, before anything is copied
    copy = profile_copy(root, profile)
    print(f"profile {profile}: running in {copy.relative_to(root)} (a copy of the project; its tables and "
          f"figures go to {copy.relative_to(root)}/paper)", flush=True)
    return subprocess.run([sys.executable, "-m", "avlib", *argv], cwd=copy, env=child_env(copy, 1)).returncode


def train_matrix(root: Path, make_executor: Callable[[], LocalExecutor | RayExecutor], only: list[str] | None,
                 plan_only: bool) -> int | None:
    """Steps 1 and 2 of the module docstring: record the traces, print the plan, train its stages with the
    executor ``make_executor`` gives (recording each in ``dvc.lock``). Returns an exit status to stop with
    (a failure or an interruption, or ``plan_only``), or ``None`` when every planned stage trained."""

    params = config.load(root / "params.yaml")
    lockfile.check(root)
    if not plan_only and dvc_repro(root, child_env(root, params.protocol.threads), "trace_prep"):
        return 1
    executor = make_executor()
    try:
        plan = make_plan(root, executor.parallel, only)  # after trace_prep: new traces may put stages out of date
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
    if runner.interrupted:
        print(f"{len(runner.interrupted)} training stages interrupted ({', '.join(runner.interrupted)}): their "
              f"checkpoints hold their last completed episode; run the same command again to resume them.",
              file=sys.stderr)
    if failed:
        print(f"{len(failed)} training stages failed ({', '.join(failed)}); the rest are recorded. Fix the cause "
              f"(see data/logs) and run again: finished stages are not rerun.", file=sys.stderr)
    return 1 if failed or runner.interrupted else None


def reproduce(root: Path | None = None, jobs: int | None = None, profile: str | None = None,
              plan_only: bool = False, training: bool = True, only: list[str] | None = None) -> int:
    """Run the whole pipeline (see the module docstring); returns the exit status.

    ``only`` (shell-style patterns, see :func:`selected`) trains just the stages it picks and then stops: the
    paper is not rebuilt from a partly trained matrix (``make paper`` does that from whatever runs exist).

    ``training=False`` (``make paper``) trains nothing: it rebuilds only the analysis and ``paper/`` from the runs
    already in ``data/runs`` (committed or local), whatever state the training stages are in.
    """

    root = Path(root or paths.ROOT)
    env = child_env(root, config.load(root / "params.yaml").protocol.threads)
    if not training:
        lockfile.check(root)
        return dvc_repro(root, env, "--single-item", *PAPER_STAGES)
    argv = ["reproduce", *(["--jobs", str(jobs)] if jobs else []), *(["--plan"] if plan_only else []),
            *(["--only", *only] if only else [])]
    forwarded = run_in_profile_copy(root, profile, argv)
    if forwarded is not None:
        return forwarded
    code = train_matrix(root, lambda: LocalExecutor(jobs or os.cpu_count() or 1), only, plan_only)
    if code is not None:
        return code
    if only:
        print("trained the stages --only picked; the paper is not rebuilt (make paper does, from the runs in "
              "data/runs)", flush=True)
        return 0
    return dvc_repro(root, env)
