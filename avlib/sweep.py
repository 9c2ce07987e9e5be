"""``avlib sweep``: the training matrix's trials on this machine or on a Ray cluster, recorded by DVC.

The same plan as ``avlib reproduce`` (every training stage out of date, or interrupted with its checkpoint here)
and the same trial (:func:`avlib.executors.run_stage`, the stage's own command), but the executor is a choice:
``local`` child processes, or ``ray`` tasks on a cluster (``--address``; without it a Ray instance on this
machine). Each finished trial is recorded in ``dvc.lock`` at once (:mod:`avlib.lockfile`), so afterwards
``dvc status`` finds the training stages up to date and ``dvc repro`` (or ``make paper``) goes on with the analysis
and the paper.

Run folders, checkpoints and logs live under the project root, which every node must see at the same path
(README, "Sweeps on a cluster").
"""

from __future__ import annotations

import os
from pathlib import Path

from avlib import paths
from avlib.executors import LocalExecutor, RayExecutor
from avlib.reproduce import run_in_profile_copy, train_matrix

BACKENDS = ("local", "ray")


def sweep(root: Path | None = None, backend: str = "local", address: str | None = None, cpus_per_trial: float = 1.0,
          gpus_per_trial: float = 0.0, jobs: int | None = None, profile: str | None = None,
          only: list[str] | None = None, plan_only: bool = False, yes: bool = False) -> int:
    """Train every planned stage with ``backend`` and record it in ``dvc.lock``; returns the exit status. ``yes``
    trains the stages longer than a day of one core too (:func:`avlib.plan.make_plan`)."""
    if backend not in BACKENDS:
        raise ValueError(f"--backend {backend!r}: choose one of {', '.join(BACKENDS)}")
    if cpus_per_trial <= 0 or gpus_per_trial < 0:
        raise ValueError(f"--cpus-per-trial {cpus_per_trial:g} must be > 0 and --gpus-per-trial {gpus_per_trial:g} "
                         f">= 0")
    if backend == "local" and address:
        raise ValueError("--address names a Ray cluster: use it with --backend ray")
    root = Path(root or paths.ROOT)
    argv = ["sweep", "--backend", backend, "--cpus-per-trial", f"{cpus_per_trial:g}",
            "--gpus-per-trial", f"{gpus_per_trial:g}", *(["--address", address] if address else []),
            *(["--jobs", str(jobs)] if jobs else []), *(["--plan"] if plan_only else []),
            *(["--only", *only] if only else []), *(["--yes"] if yes else [])]
    forwarded = run_in_profile_copy(root, profile, argv)
    if forwarded is not None:
        return forwarded

    def make_executor() -> LocalExecutor | RayExecutor:
        if backend == "ray":
            require_ray()
            if plan_only and not address:  # a plan starts no Ray instance: the one it would start has this machine
                return LocalExecutor(_local_ray_parallel(cpus_per_trial, gpus_per_trial))
            return RayExecutor(address, cpus_per_trial, gpus_per_trial)
        return LocalExecutor(jobs or max(1, int((os.cpu_count() or 1) // cpus_per_trial)))

    code = train_matrix(root, make_executor, only, plan_only, yes=yes)
    if code is not None:
        return code
    print("sweep done: every trained stage is recorded in dvc.lock; `make paper` (or `dvc repro`) builds the "
          "analysis and paper/ from them", flush=True)
    return 0


def _local_ray_parallel(cpus: float, gpus: float) -> int:
    """Trials at once on a Ray instance started on this machine (its cores and GPUs), as
    :class:`~avlib.executors.RayExecutor` counts them on a cluster."""
    import torch

    fits = [have / need for have, need in ((os.cpu_count() or 1, cpus), (torch.cuda.device_count(), gpus)) if need]
    return max(1, int(min(fits)))


def require_ray() -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        raise ValueError("--backend ray needs the optional Ray extra: run `make ray` (environment-ray.lock)") from None
