"""The training plan of ``avlib reproduce``: which training stages run, why, and how long each will take.

Read from ``dvc.yaml``, ``dvc status`` and the run folders (:func:`make_plan`); :mod:`avlib.plan_text` writes it
for the console and :mod:`avlib.runner` runs it.
"""

from __future__ import annotations

import fnmatch
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from avlib import paths
from avlib.estimate import Estimate, estimate

if TYPE_CHECKING:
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


def run_status(out: Path) -> tuple[str | None, int]:
    """``(status, episodes_done)`` of the run folder's ``run.json`` (``(None, 0)`` when absent or unreadable)."""
    try:
        meta = json.loads((out / "run.json").read_text())
        return str(meta.get("status")), int(meta.get("episodes_done", 0))
    except (OSError, ValueError, TypeError):
        return None, 0


def selected(stage_name: str, run: str, only: list[str] | None) -> bool:
    """Whether ``--only`` patterns (shell-style) pick a training stage, by its DVC name
    (``train_vista@exp1-2``) or its run (``vista/a2c-cnn/trial2``); no patterns pick every stage."""
    return not only or any(fnmatch.fnmatchcase(stage_name, p) or fnmatch.fnmatchcase(run, p)
                           or fnmatch.fnmatchcase(run, p.rstrip("/") + "/*") for p in only)


def make_plan(root: Path, jobs: int | None = None, only: list[str] | None = None) -> Plan:
    """Read ``dvc.yaml``, ``dvc status`` and the run folders: the training stages to run and their estimates
    (only those ``only`` selects, see :func:`selected`)."""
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
        if not selected(stage.addressing, f"{suite}/{cfg}/{slot}", only):
            continue
        out = root / outs[0]
        status, done = run_status(out)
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
                           params.budget.max_episode_steps)
        cmds = stage.cmd if isinstance(stage.cmd, list) else [stage.cmd]
        training.append(TrainingStage(stage.addressing, cmds, out, suite, cfg, trial, reason, max(left, 0), est,
                                      unused_slot))
    training.sort(key=lambda s: -(s.seconds or 0.0))  # longest first: the last stages to start are the short ones
    return Plan(training, current, params, jobs or os.cpu_count() or 1, device)

