"""Runs a plan's training stages (:mod:`avlib.plan`) through an executor and records each in ``dvc.lock``.

While it runs, each trial's progress lines (episodes done / total, latest evaluation return, ETA) appear prefixed
by the stage name, and the full log of every stage goes to ``data/logs/<stage>.log``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from pathlib import Path

from avlib import console, lockfile, paths, stage_lock
from avlib.executors import STARTED, STOP_WAIT_S, LocalExecutor, RayExecutor
from avlib.plan import Plan, TrainingStage, run_status
from avlib.stages.train import write_skipped
from avlib.train.loop import format_duration

PROGRESS = re.compile(r": episode \d+/\d+")
"""A trainer's progress line (:func:`avlib.train.loop.progress_line`)."""


def dvc_repro(root: Path, env: dict[str, str], *args: str, log: Path | None = None) -> int:
    """``dvc repro ARGS`` in ``root``; returns the exit status. Given ``log``, its output goes to that file only;
    else to ``data/logs/dvc-repro.log`` and to the console without papermill's tracebacks
    (:func:`avlib.console.run_shown`). On Ctrl-C (which reaches DVC too) DVC gets :data:`STOP_WAIT_S` to stop its
    stage and let go of its lock before it is killed; then the ``KeyboardInterrupt`` goes on."""
    if log is None:
        return console.run_shown([*_dvc(), "repro", *args], root, env, root / "data" / "logs" / "dvc-repro.log",
                                 STOP_WAIT_S)
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as fh:
        proc = subprocess.Popen([*_dvc(), "repro", *args], cwd=root, env=env, stdout=fh, stderr=subprocess.STDOUT)
        try:
            return proc.wait()
        except KeyboardInterrupt:
            try:
                proc.wait(timeout=STOP_WAIT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            raise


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



def follow(stage: TrainingStage, log: Path, done: threading.Event, say: Callable[[str], None],
           on_start: Callable[[], None] | None = None, start: int = 0) -> None:
    """Print the progress lines of ``stage``'s log (which its trial appends to, wherever it runs, from byte
    ``start`` on) until ``done``; call ``on_start`` when the log says the trial started (on a queueing executor,
    long after its submission)."""
    pos, shown = start, console.Shown()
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
            if shown(text) and (PROGRESS.search(text) or any(k in text for k in SHOWN)) \
                    and not any(k in text for k in HIDDEN):  # no traceback frames
                say(f"[{stage.name}] {text}")
            if on_start is not None and text.startswith(STARTED):
                on_start()
        if finished:
            return


KERNEL_DID_NOT_START = ("Kernel didn't respond in", "ZMQError: Address already in use")
"""What a trial's log holds when its notebook's kernel never started: two kernels started at once may pick the same
free port (a race in Jupyter's port choice), so nothing was trained and the stage can simply run again."""


def kernel_did_not_start(log: Path) -> bool:
    """Whether ``log`` says the trial's kernel never started (:data:`KERNEL_DID_NOT_START`) and no cell ran."""
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return False
    return any(k in text for k in KERNEL_DID_NOT_START) and "Executing Cell" not in text


SHOWN = ("Error", "Moved it to", "resumed from", STARTED, "Ray gave up")
"""Besides progress lines, the log lines the console shows."""
HIDDEN = ("zmq.error.",)
"""Lines never shown: a stopped trial's kernel reporting that its sockets are closed (``ZMQError``)."""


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
        if stage.restart:  # named by --restart: from the start, not from where its checkpoint stopped
            paths.pipeline_checkpoint(stage.out, self.root).unlink(missing_ok=True)
        code = self._attempt(stage, log)
        if code and kernel_did_not_start(log):  # nothing trained: its notebook never ran a cell
            self.say(f"[{stage.name}] its notebook's kernel did not start (two kernels took one port); once more")
            code = self._attempt(stage, log)
        return code

    def _attempt(self, stage: TrainingStage, log: Path) -> int:
        """Run ``stage``'s command once, its log appended to ``log``, its progress lines on the console."""
        done = threading.Event()
        began = lambda: self.began.setdefault(stage.name, time.monotonic())  # noqa: E731
        shower = threading.Thread(target=follow, args=(stage, log, done, self.say, began, log.stat().st_size),
                                  daemon=True)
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
                        status, at = run_status(stage.out)  # the folder went first: this run.json is this sitting's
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
