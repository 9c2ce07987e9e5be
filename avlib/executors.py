"""Where a training stage runs: a child process on this machine, or a task on a Ray cluster.

A trial is one pure function of its stage: :func:`run_stage` runs the stage's own commands from ``dvc.yaml`` in
the project root and they write its run folder; nothing else about it depends on where it runs. Both executors
call that one function, so a trial gives the same ``episodes.csv`` (timing columns aside) locally and on a Ray
worker.

The run folder, its checkpoint (``data/checkpoints``) and its log (``data/logs/<stage>.log``) live under the
project root, which every Ray node must see at the same path (a shared file system; on one machine it trivially
is). A trial whose worker dies, the process or its whole node, is retried by Ray on another worker and resumes
from its last checkpoint there.
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from pathlib import Path

LOCK_WAIT_S = 120.0
"""How long a (retried) trial waits for the previous attempt's process to let go of the run folder."""
STOP_WAIT_S = 120.0
"""How long an interrupted trial gets to checkpoint its last completed episode before it is killed."""
STARTED = "started on "
"""How a trial's log header begins (the runner times the trial from it)."""
_PR_SET_PDEATHSIG = 1


class TrialKilled(RuntimeError):
    """A trial's process was killed by a signal (OOM killer, a stopped worker): not its own failure, so it is
    retried and resumes from its checkpoint."""


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """The child's own session (so it can be signalled as a group), SIGINT (how a trial is stopped) not ignored,
    and death when its parent dies: a trial never outlives the worker that runs it, so a retried trial is the only
    writer of its run folder."""
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a driver started in the background inherits SIGINT ignored
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


def _wait_for_previous_owner(out: Path) -> None:
    """Block until no process holds ``out``'s ``train.lock`` (an attempt being killed lets go within a second)."""
    lock = out / "train.lock"
    deadline = time.monotonic() + LOCK_WAIT_S
    while lock.exists() and time.monotonic() < deadline:
        try:
            fd = os.open(lock, os.O_RDONLY)
        except FileNotFoundError:
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            time.sleep(0.5)
        finally:
            os.close(fd)


def run_stage(root: str | Path, name: str, cmds: list[str], out: str | Path, env: dict[str, str], log: str | Path,
              on_start: Callable[[subprocess.Popen], None] | None = None) -> int:
    """Run one training stage: its commands in ``root``, output appended to ``log``; returns the exit status
    (negative: killed by that signal).

    As ``dvc repro`` does, the stage's output folder is removed first; its checkpoint is not an output, so the
    stage resumes from it. ``on_start`` receives each child process (to interrupt it from another thread).
    A ``KeyboardInterrupt`` here (Ctrl-C, or ``ray.cancel``) is passed on to the child as SIGINT, which
    checkpoints its last completed episode, and then re-raised.
    """
    root, out, log = Path(root), Path(root) / out, Path(log)
    _wait_for_previous_owner(out)
    shutil.rmtree(out, ignore_errors=True)
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as fh:
        fh.write(f"{STARTED}{_where()}\n")
        fh.flush()
        for cmd in cmds:
            proc = subprocess.Popen(cmd, shell=True, cwd=root, env=env, stdout=fh, stderr=subprocess.STDOUT,
                                    preexec_fn=_die_with_parent)
            if on_start is not None:
                on_start(proc)
            try:
                code = proc.wait()
            except KeyboardInterrupt:
                stop(proc)
                raise
            if code:
                return code
    return 0


def stop(proc: subprocess.Popen) -> None:
    """SIGINT a trial's process group (it checkpoints and exits); SIGKILL it if it has not gone in time."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=STOP_WAIT_S)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


class _Running:
    """The handles of the trials running now, by stage name (thread-safe): what an interrupt reaches."""

    def __init__(self) -> None:
        self._handles: dict[str, object] = {}
        self._lock = threading.Lock()

    def add(self, name: str, handle: object) -> None:
        with self._lock:
            self._handles[name] = handle

    def remove(self, name: str) -> None:
        with self._lock:
            self._handles.pop(name, None)

    def handles(self) -> list:
        with self._lock:
            return list(self._handles.values())


def _where() -> str:
    """Host, Ray node (when in a Ray worker) and pid of this process, for the stage's log."""
    node = ""
    with contextlib.suppress(Exception):
        import ray

        if ray.is_initialized():
            node = f", node {ray.get_runtime_context().get_node_id()[:12]}"
    return f"{socket.gethostname()}{node}, pid {os.getpid()}"


class LocalExecutor:
    """Trials as child processes of this one, ``jobs`` at once."""

    def __init__(self, jobs: int) -> None:
        self.slots = self.parallel = jobs
        self._running = _Running()

    def describe(self) -> str:
        return f"{self.slots} at once on this machine"

    def run(self, root: Path, name: str, cmds: list[str], out: Path, env: dict[str, str], log: Path) -> int:
        try:
            return run_stage(root, name, cmds, out, env, log, on_start=lambda proc: self._running.add(name, proc))
        finally:
            self._running.remove(name)

    def interrupt(self) -> None:
        """Stop every running trial at its last completed episode (in parallel), then return."""
        threads = [threading.Thread(target=stop, args=(p,)) for p in self._running.handles()]
        for t in threads:
            t.start()
        for t in threads:
            t.join()

    def close(self) -> None:
        pass


def _ray_trial(root: str, name: str, cmds: list[str], out: str, env: dict[str, str], log: str) -> int:
    """The Ray task of one trial: :func:`run_stage` with the GPUs Ray gave this worker; a trial killed by a
    signal raises :class:`TrialKilled`, which Ray retries."""
    env = dict(env)
    if "CUDA_VISIBLE_DEVICES" in os.environ:  # set by Ray from the task's num_gpus
        env["CUDA_VISIBLE_DEVICES"] = os.environ["CUDA_VISIBLE_DEVICES"]
    code = run_stage(root, name, cmds, out, env, log)
    if code < 0:
        raise TrialKilled(f"{name}: killed by signal {-code}")
    return code


class RayExecutor:
    """Trials as Ray tasks on a cluster (``address``) or on a Ray instance started here (``address=None``).

    Ray schedules them by the resources each asks for (``cpus`` and ``gpus`` per trial; fractional GPUs pack
    several trials on one GPU) and retries a trial whose worker or node died, up to ``retries`` times.
    """

    def __init__(self, address: str | None, cpus: float, gpus: float, retries: int = 3) -> None:
        import ray

        self._ray = ray
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level="ERROR",
                     configure_logging=True)
        except ConnectionError as exc:  # unreachable, or (Ray 2.61 on) no token for the cluster's token check
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            raise ValueError(f"cannot connect to {where}: {' '.join(str(exc).split())}") from None
        self.slots = 1 << 16  # every trial is submitted at once; Ray queues those that do not fit
        self._task = ray.remote(_ray_trial).options(num_cpus=cpus, num_gpus=gpus, max_retries=retries,
                                                    retry_exceptions=[TrialKilled])
        self._running = _Running()
        res = ray.cluster_resources()
        fits = [have / need for have, need in ((res.get("CPU", 0), cpus), (res.get("GPU", 0), gpus)) if need]
        self.parallel = max(1, int(min(fits))) if fits else 1
        """Trials that can run at once on the cluster as it is now (for the plan's estimate)."""
        self._resources = f"{int(res.get('CPU', 0))} CPUs, {res.get('GPU', 0):g} GPUs"
        self._per_trial = f"{cpus:g} CPU{'s' if cpus != 1 else ''}" + (f", {gpus:g} GPU" if gpus else "")

    def describe(self) -> str:
        nodes = sum(1 for n in self._ray.nodes() if n.get("Alive"))
        return f"Ray tasks on {nodes} node(s) ({self._resources}), {self._per_trial} each"

    def run(self, root: Path, name: str, cmds: list[str], out: Path, env: dict[str, str], log: Path) -> int:
        ref = self._task.remote(str(root), name, cmds, str(out), env, str(log))
        self._running.add(name, ref)
        try:
            return int(self._ray.get(ref))
        except self._ray.exceptions.TaskCancelledError:
            return 130
        except self._ray.exceptions.RayError as exc:  # retries used up, or the trial's own error
            with log.open("a") as fh:
                fh.write(f"{name}: Ray gave up: {exc}\n")
            return 1
        finally:
            self._running.remove(name)

    def interrupt(self) -> None:
        """Cancel every trial: queued ones never start, running ones get SIGINT and checkpoint."""
        refs = self._running.handles()
        for ref in refs:
            with contextlib.suppress(Exception):
                self._ray.cancel(ref)
        with contextlib.suppress(Exception):
            self._ray.wait(refs, num_returns=len(refs), timeout=STOP_WAIT_S + 10)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._ray.shutdown()
