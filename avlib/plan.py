"""The training plan of ``avlib reproduce``: which training stages run, why, and how long each will take.

Read from ``dvc.yaml``, ``dvc status`` and the run folders (:func:`make_plan`); :mod:`avlib.plan_text` writes it
for the console and :mod:`avlib.runner` runs it.
"""

from __future__ import annotations

import json
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from avlib import config, paths, stage_lock, stage_patterns
from avlib.estimate import Estimate, estimate

if TYPE_CHECKING:
    from dvc.repo import Repo

    from avlib.config import Params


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
    restart: bool = False
    """Named by ``--restart``: its checkpoint is removed first, so it trains from the start."""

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
    kept: list[TrainingStage] = field(default_factory=list)
    """Committed runs that would train again (out of date, no checkpoint here to resume): left as they are."""
    held: list[TrainingStage] = field(default_factory=list)
    """Stages longer than a day of this machine, or without a measurement: they train only when confirmed."""
    busy: list[TrainingStage] = field(default_factory=list)
    """Stages another live process is training now (DVC's lock of their outputs names it): left to it."""
    after_traces: int = 0
    """Of the stages up to date, those that are once ``trace_prep`` records the traces (not recorded here yet)."""
    cores: int = field(default_factory=lambda: os.cpu_count() or 1)
    gpu: str | None = None
    """The CUDA device's name, ``None`` without one."""

    @property
    def profile(self) -> str:
        return self.params.profile


def known_seconds(stages: list[TrainingStage]) -> tuple[float, int]:
    """``(seconds, unknown)``: the one-core seconds of the stages with an estimate, and how many have none."""
    times = [s.seconds for s in stages]
    return float(sum(t for t in times if t is not None)), sum(t is None for t in times)


def needs_confirmation(stage: TrainingStage) -> bool:
    """Whether a stage trains only with ``--yes``: longer than :data:`DAY_S` here, or without a measurement."""
    return not stage.unused and (stage.seconds is None or stage.seconds > DAY_S)


def run_status(out: Path) -> tuple[str | None, int]:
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


DAY_S = 24 * 3600.0
"""A training stage estimated to take longer than this (one core of this machine) trains only with ``--yes``."""
UPSTREAM = ("trace_prep",)
"""The stages the training depends on: run before it."""
KEPT = "kept (no checkpoint here; `--restart` to train it again)"
"""Why a committed run that is out of date does not train."""
BUSY = "another process is training it, left to it"
"""Why a stage whose outputs another live process holds in DVC's lock does not train."""


def committed_runs(root: Path) -> set[Path]:
    """The run folders (``data/runs/<suite>/<config>/trial<k>``, relative to ``root``) with files tracked by git
    (none when ``root`` is not a git work tree)."""
    listed = subprocess.run(["git", "ls-files", "-z", "--", "data/runs"], cwd=root, capture_output=True)
    if listed.returncode:
        return set()
    return {Path(*Path(name).parts[:5]) for name in listed.stdout.decode().split("\0") if len(Path(name).parts) > 5}


def run_folder(stage: object) -> Path | None:
    """A training stage's one output, its run folder ``data/runs/<suite>/<config>/trial<k>`` (relative to the
    project root); ``None`` for any other DVC stage."""
    outs = [Path(o.def_path) for o in stage.outs]  # type: ignore[attr-defined]
    if len(outs) != 1 or outs[0].parts[:2] != ("data", "runs") or len(outs[0].parts) != 5:
        return None
    return outs[0]


def stages_after_training(root: Path) -> list[str]:
    """The stages that follow the training (baselines, analysis, paper), in ``dvc.yaml``'s order."""
    from dvc.repo import Repo

    with Repo(str(root)) as repo:
        return [s.addressing for s in repo.index.stages if run_folder(s) is None and s.addressing not in UPSTREAM]


def waits_for_upstream(changes: list, pending: list[Path]) -> bool:
    """Whether a stage's ``dvc status`` entries say only that deps under ``pending`` (the outputs of an
    upstream stage that has not run here, whose own deps, parameters and command are unchanged) are missing."""
    if not pending or not changes or not all(isinstance(c, dict) and set(c) == {"changed deps"} for c in changes):
        return False
    deps = {path: what for change in changes for path, what in change["changed deps"].items()}
    return bool(deps) and all(what == "deleted" and any(Path(path).is_relative_to(p) for p in pending)
                              for path, what in deps.items())


def pending_outputs(stages: list, changed: dict) -> list[Path]:
    """The outputs of the :data:`UPSTREAM` stages whose only change is that their outputs are not here (a fresh
    clone: the traces are not recorded yet); running them writes what the committed lock expects."""
    pending = []
    for stage in stages:
        changes = changed.get(stage.addressing)
        if stage.addressing in UPSTREAM and changes and all(
                isinstance(c, dict) and set(c) == {"changed outs"} for c in changes):
            pending += [Path(o.def_path) for o in stage.outs]
    return pending


def make_plan(root: Path, jobs: int | None = None, only: list[str] | None = None,
              restart: list[str] | None = None, yes: bool = False) -> Plan:
    """Read ``dvc.yaml``, ``dvc status`` and the run folders: the training stages to run and their estimates
    (only those ``only`` selects, see :func:`selected`). The stages ``restart`` picks (same patterns; none by
    default) train from the start whatever their state; a committed run is otherwise never replaced. Without
    ``yes``, a stage :func:`needs_confirmation` goes to :attr:`Plan.held`.

    Planned before ``trace_prep`` runs: a stage whose only change is that the traces are not recorded here yet
    counts as up to date (:func:`waits_for_upstream`)."""
    import torch
    from dvc.repo import Repo

    params = config.load(root / "params.yaml")
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else None
    device = "cuda" if gpu else "cpu"
    runs_dir = root / "data" / "runs"
    committed = committed_runs(root)
    with Repo(str(root)) as repo:
        stages = list(repo.index.stages)
        changed, busy_by = stage_status(repo, stages)
    pending = pending_outputs(stages, changed)
    training, kept, busy, current, after_traces, every = [], [], [], 0, 0, []
    for stage in stages:
        folder = run_folder(stage)
        if folder is None:
            continue
        _, _, suite, cfg, slot = folder.parts
        run = f"{suite}/{cfg}/{slot}"
        every.append((stage.addressing, run))
        if not selected(stage.addressing, run, only):
            continue
        out = root / folder
        status, done = run_status(out)
        has_ckpt = paths.pipeline_checkpoint(out, root).is_file()
        trial = int(slot.removeprefix("trial"))
        unused_slot = params.seed_of_run(suite, trial) is None
        restarted = bool(restart) and selected(stage.addressing, run, restart)
        waits = stage.addressing in changed and waits_for_upstream(changed[stage.addressing], pending)
        if waits and not restarted and (status in (None, "complete") or not has_ckpt or unused_slot):
            current, after_traces = current + 1, after_traces + 1
            continue
        if stage.addressing in busy_by:
            reason = f"{BUSY} ({busy_by[stage.addressing]})"
        elif restarted:
            reason, has_ckpt = "--restart: trains from the start" + (
                f", replacing the {done} episodes in its folder" if done else ""), False
        elif stage.addressing in changed and not waits:
            reason = "out of date"
            if has_ckpt and done:
                reason += f"; resumes from its checkpoint (episode {done})"
            elif folder in committed and (done or not unused_slot):
                reason = f"committed run ({done} episodes, {status or 'no run.json'}), out of date; {KEPT}"
            elif done:
                reason += f"; no checkpoint here: trains from the start, replacing the {done} episodes in its folder"
        elif status not in (None, "complete") and has_ckpt and not unused_slot:
            reason = f"{status} at episode {done}; resumes from its checkpoint"
        else:
            current += 1
            continue
        algo, model = cfg.split("-", 1)
        env_id = params.suite_env_id(suite)
        if unused_slot:
            left, reason = 0, ("--restart: " if restarted else "") + "a slot this profile leaves unused (writes skipped.json)"
            est = Estimate(0.0, "nothing to train")
        else:
            left = params.episodes(suite) - (done if has_ckpt else 0)
            overrides = params.suites[suite].overrides
            own = ", ".join(k for k in ("algos", "models", "protocol") if getattr(overrides, k)) or None
            est = estimate(runs_dir, suite, env_id, algo, model, params.for_suite(suite).models.precision, device,
                           params.budget.max_episode_steps, params.assumed_steps(suite), own)
        cmds = stage.cmd if isinstance(stage.cmd, list) else [stage.cmd]
        planned = TrainingStage(stage.addressing, cmds, out, suite, cfg, trial, reason, max(left, 0), est,
                                unused_slot, restarted)
        (busy if stage.addressing in busy_by else kept if reason.endswith(KEPT) else training).append(planned)
    stage_patterns.require_matches(only, every)
    stage_patterns.require_matches(restart, every, "--restart")
    training.sort(key=lambda s: -(s.seconds or 0.0))  # longest first: the last stages to start are the short ones
    held = [] if yes else [s for s in training if needs_confirmation(s)]
    to_run = [s for s in training if not any(s is h for h in held)]
    return Plan(to_run, current, params, jobs or os.cpu_count() or 1, device, kept, held, busy, after_traces, gpu=gpu)


def stage_status(repo: Repo, stages: list) -> tuple[dict, dict[str, str]]:
    """``dvc status`` of ``stages``, one stage at a time: ``(changed, busy)``, the changes as ``Repo.status``
    gives them, and the stages whose outputs another live process holds in DVC's lock (a runner training them,
    a ``dvc repro``) with that process as DVC names it (``pid N: command``); their status is not read."""
    from dvc.lock import LockError

    changed: dict = {}
    busy: dict[str, str] = {}
    with repo.lock:
        for stage in stages:
            try:
                changed.update(stage.status(check_updates=True))
            except LockError as exc:
                busy[stage.addressing] = stage_lock.holders(exc) or "pid unknown"
    return changed, busy
