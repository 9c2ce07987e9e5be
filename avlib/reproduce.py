"""``avlib reproduce`` (what ``make reproduce`` runs): the whole pipeline, training trials in parallel.

DVC runs one stage at a time, so on its own it leaves all cores but one idle for the days a paper-budget run
takes. This runner keeps DVC as the record of every stage and only schedules the training matrix itself:

1. ``dvc repro`` of the stages the training depends on (``trace_prep``);
2. every training stage that is out of date (per ``dvc status``), or up to date but holding a run that stopped
   before its budget while its checkpoint is here, runs through its own ``cmd`` from ``dvc.yaml``, as many at
   once as ``--jobs`` (default: one per core) with ``protocol.threads`` threads each, longest first. As DVC
   does, the stage's output folder is removed first; the checkpoint (``data/checkpoints``, not an output) is
   not, so a stage stopped at any point resumes. Each stage is recorded with ``dvc commit`` as soon as it ends;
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
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from avlib import paths
from avlib.estimate import Estimate, estimate
from avlib.train.loop import format_duration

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
    reason: str
    episodes_left: int
    estimate: Estimate

    @property
    def seconds(self) -> float | None:
        """Estimated seconds for the episodes it has left."""
        return self.estimate.seconds(self.episodes_left)


@dataclass
class Plan:
    """What :func:`run` will do."""

    training: list[TrainingStage]
    up_to_date: int
    profile: str
    jobs: int
    device: str

    def training_seconds(self) -> float | None:
        """Estimated one-core seconds of all planned training (``None`` if any stage has no estimate)."""
        times = [s.seconds for s in self.training]
        return None if any(t is None for t in times) else float(sum(times))  # type: ignore[arg-type]


def dvc_repro(root: Path, env: dict[str, str], *args: str) -> int:
    """``dvc repro ARGS`` in ``root``, its output on the console; returns the exit status."""
    return subprocess.run([*_dvc(), "repro", *args], cwd=root, env=env).returncode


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


def make_plan(root: Path, jobs: int | None = None) -> Plan:
    """Read ``dvc.yaml``, ``dvc status`` and the run folders: the training stages to run and their estimates."""
    import torch
    from dvc.repo import Repo

    from avlib import config

    params = config.load(root / "params.yaml")
    device = "cuda" if torch.cuda.is_available() else "cpu"
    runs_dir = root / "data" / "runs"
    with Repo(str(root)) as repo:
        stages = list(repo.index.stages)
        changed = repo.status()
    training, current = [], 0
    for stage in stages:
        outs = [Path(o.def_path) for o in stage.outs]
        if len(outs) != 1 or outs[0].parts[:2] != ("data", "runs") or len(outs[0].parts) != 5:
            continue  # not a training stage: data/runs/<suite>/<config>/trial<k>
        _, _, suite, cfg, slot = outs[0].parts
        out = root / outs[0]
        status, done = _run_status(out)
        has_ckpt = paths.pipeline_checkpoint(out, root).is_file()
        unused_slot = params.seed_of_trial(int(slot[5:])) is None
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
        env_id = getattr(params.envs, config.SUITES[suite].envs).id
        if unused_slot:
            left, reason = 0, "a slot this profile leaves unused (writes skipped.json)"
            est = Estimate(0.0, "nothing to train")
        else:
            left = params.budget.episodes(suite) - (done if has_ckpt else 0)
            est = estimate(runs_dir, suite, env_id, algo, model, params.models.precision, device,
                           params.budget.max_episode_steps)
        cmds = stage.cmd if isinstance(stage.cmd, list) else [stage.cmd]
        training.append(TrainingStage(stage.addressing, cmds, out, suite, cfg, reason, max(left, 0), est))
    training.sort(key=lambda s: -(s.seconds or 0.0))  # longest first: the last stages to start are the short ones
    return Plan(training, current, params.profile, jobs or os.cpu_count() or 1, device)


def describe(plan: Plan) -> list[str]:
    """The plan as console lines: one per training stage, then the totals (and, on a CPU, how to go smaller)."""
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
                     f"parallel jobs; then baselines, analysis and paper")
        if plan.device == "cpu" and wall > CPU_WARNING_HOURS * 3600 and plan.profile == "paper":
            lines.append(f"no GPU here: the paper profile will take ~{format_duration(wall)}. Every table and figure "
                         f"on a small budget: make reproduce PROFILE=quick (minutes; runs in build/profile-quick)")
    return lines


def _stream(stage: TrainingStage, proc: subprocess.Popen, log: Path, say: callable) -> None:
    with log.open("a") as fh:
        for line in proc.stdout:  # type: ignore[union-attr]
            fh.write(line)
            fh.flush()
            text = line.rstrip()
            if PROGRESS.search(text) or "Error" in text or "Moved it to" in text:
                say(f"[{stage.name}] {text.split(' - ', 1)[-1]}")


class Runner:
    """Runs a :class:`Plan`'s training stages in parallel, records each with ``dvc commit``, then the rest."""

    def __init__(self, root: Path, plan: Plan, threads: int) -> None:
        self.root, self.plan, self.env = root, plan, child_env(root, threads)
        self.procs: dict[str, subprocess.Popen] = {}
        self.lock = threading.Lock()
        self.logs = root / "data" / "logs"

    def say(self, text: str) -> None:
        with self.lock:
            print(text, flush=True)

    def _train(self, stage: TrainingStage) -> int:
        shutil.rmtree(stage.out, ignore_errors=True)  # as dvc repro does before it runs a stage
        self.logs.mkdir(parents=True, exist_ok=True)
        log = self.logs / f"{stage.name}.log"
        log.write_text("")
        for cmd in stage.cmd:
            proc = subprocess.Popen(cmd, shell=True, cwd=self.root, env=self.env, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True, start_new_session=True)
            with self.lock:
                self.procs[stage.name] = proc
            _stream(stage, proc, log, self.say)
            code = proc.wait()
            with self.lock:
                self.procs.pop(stage.name, None)
            if code:
                return code
        return 0

    def interrupt(self) -> None:
        """Ctrl-C every running trial (each checkpoints its last completed episode), then wait for them."""
        with self.lock:
            procs = list(self.procs.values())
        for proc in procs:
            try:
                os.killpg(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + 120
        for proc in procs:
            try:
                proc.wait(timeout=max(1.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)

    def commit(self, names: list[str]) -> None:
        if names:
            subprocess.run([*_dvc(), "commit", "--force", "--quiet", *names], cwd=self.root, env=self.env,
                           check=True)

    def train_all(self) -> list[str]:
        """Run the planned training stages, ``plan.jobs`` at once; returns the names of those that failed."""
        failed: list[str] = []
        todo = list(self.plan.training)
        done, started = 0, time.monotonic()
        with ThreadPoolExecutor(max_workers=self.plan.jobs) as pool:
            running: dict[Future, tuple[TrainingStage, float]] = {}
            try:
                while todo or running:
                    while todo and len(running) < self.plan.jobs:
                        stage = todo.pop(0)
                        self.say(f"[{stage.name}] started: {stage.suite}/{stage.config} {stage.out.name} ({stage.reason})")
                        running[pool.submit(self._train, stage)] = (stage, time.monotonic())
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for future in finished:
                        stage, t0 = running.pop(future)
                        code = future.result()
                        done += 1
                        took = format_duration(time.monotonic() - t0)
                        if code == 0:
                            try:
                                self.commit([stage.name])
                            except subprocess.CalledProcessError as exc:
                                failed.append(stage.name)
                                self.say(f"[{stage.name}] trained, but `dvc commit` failed (exit {exc.returncode}); "
                                         f"its run folder is complete: record it with `dvc commit {stage.name}`")
                                continue
                            so_far = format_duration(time.monotonic() - started)
                            self.say(f"[{stage.name}] finished in {took}, recorded in dvc.lock "
                                     f"({done}/{len(self.plan.training)} done, {so_far} so far)")
                        else:
                            failed.append(stage.name)
                            self.say(f"[{stage.name}] FAILED (exit {code}) after {took}; log: "
                                     f"{(self.logs / (stage.name + '.log')).relative_to(self.root)}")
            except KeyboardInterrupt:
                self.say("stopping: every trial checkpoints its last completed episode ...")
                self.interrupt()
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


def reproduce(root: Path | None = None, jobs: int | None = None, profile: str | None = None,
              plan_only: bool = False, training: bool = True) -> int:
    """Run the whole pipeline (see the module docstring); returns the exit status.

    ``training=False`` (``make paper``) trains nothing: it rebuilds only the analysis and ``paper/`` from the runs
    already in ``data/runs`` (committed or local), whatever state the training stages are in.
    """
    from avlib import config

    root = Path(root or paths.ROOT)
    if not training:
        env = child_env(root, config.load(root / "params.yaml").protocol.threads)
        return dvc_repro(root, env, "--single-item", *PAPER_STAGES)
    if profile and profile != config.load(root / "params.yaml").profile:
        copy = profile_copy(root, profile)
        print(f"profile {profile}: running in {copy.relative_to(root)} (a copy of the project; its tables and "
              f"figures go to {copy.relative_to(root)}/paper)", flush=True)
        env = child_env(copy, 1)
        cmd = [sys.executable, "-m", "avlib", "reproduce", *(["--jobs", str(jobs)] if jobs else []),
               *(["--plan"] if plan_only else [])]
        return subprocess.run(cmd, cwd=copy, env=env).returncode
    params = config.load(root / "params.yaml")
    env = child_env(root, params.protocol.threads)
    if not plan_only and dvc_repro(root, env, "trace_prep"):
        return 1
    plan = make_plan(root, jobs)  # after trace_prep: recording the traces may put training stages out of date
    runner = Runner(root, plan, params.protocol.threads)
    for line in describe(plan):
        print(line, flush=True)
    if plan_only:
        if not (root / "data" / "traces" / "synthetic").is_dir():
            print("note: the traces are not recorded here yet (trace_prep), so every VISTA stage shows as out of "
                  "date; make reproduce records them first, and stages whose runs are committed are then up to date",
                  flush=True)
        return 0
    failed = runner.train_all()
    if failed:
        print(f"{len(failed)} training stages failed ({', '.join(failed)}); the rest are recorded. Fix the cause "
              f"(see data/logs) and run again: finished stages are not rerun.", file=sys.stderr)
        return 1
    return dvc_repro(root, env)
