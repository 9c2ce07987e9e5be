"""Stage ``train`` (a matrix over ``params.yaml: experiments`` x trial slots): one trial of one configuration."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from avlib import paths
from avlib.config import Experiment
from avlib.io import write_json
from avlib.rollout import rollout
from avlib.video import write_video

if TYPE_CHECKING:
    from avlib.config import Params


def train_trial(params: Params, suite: str, algo: str, model: str, lr: float, trial: int, out_dir: str | Path,
                device: str = "auto") -> Path | None:
    """Stage ``train``: trial slot ``trial`` of configuration ``<algo>-<model>`` of ``suite``.

    Slot ``k`` trains with the active profile's ``k``-th seed. A profile with fewer seeds than slots, or with no
    episodes for the suite, leaves the unused slots as a ``skipped.json`` marker (DVC's matrix is fixed; the
    analysis ignores such folders).

    The run folder ``out_dir`` (a stage output, committed) receives ``episodes.csv`` and ``run.json``, and in slot 0
    ``eval.mp4``, the final policy's evaluation video, and ``policy.safetensors``, the final policy itself where it is
    small (:mod:`avlib.train.weights`: the CNN's, not ResNet50's); the checkpoint lives beside it under ``data/checkpoints``
    (:func:`avlib.paths.pipeline_checkpoint`), so a stage that was stopped at any point resumes from it when it runs
    again, losing at most ``protocol.checkpoint_every`` episodes. A checkpoint that cannot be resumed (damaged, or
    written with other settings) is moved aside as ``checkpoint.unusable.pt`` and the run starts over, saying why.
    Training uses ``protocol.threads`` CPU threads, so a stage gives the same bits wherever it runs.

    Returns:
        The run folder, or ``None`` for a skipped slot.
    """
    import torch

    from avlib.train import run_experiment
    from avlib.train.checkpoint import UnusableCheckpoint
    from avlib.train.weights import export_checkpoint

    out = Path(out_dir)
    seed = params.seed_of_run(suite, trial)
    if seed is None:
        write_skipped(params, suite, trial, out)
        return None
    protocol = params.for_suite(suite).protocol
    torch.set_num_threads(protocol.threads)
    experiment = Experiment(params.task_of(suite), suite, algo, model, float(lr))
    ckpt = paths.pipeline_checkpoint(out)
    # VISTA runs train on params.traces.hard_trace of the recorded traces (run_experiment's default).
    try:
        run_experiment(params, suite, experiment, seed, out, device=device, progress="lines", checkpoint_path=ckpt)
    except UnusableCheckpoint as exc:
        aside = ckpt.with_name("checkpoint.unusable.pt")
        ckpt.replace(aside)
        print(f"{exc}. Moved it to {aside}; training {experiment.name} trial {trial} from the start.", flush=True)
        run_experiment(params, suite, experiment, seed, out, device=device, progress="lines", checkpoint_path=ckpt)
    if trial == 0:  # the configuration's evaluation video, and its final policy where small enough to ship
        record_video(ckpt, out / paths.RUN_VIDEO, seed=protocol.eval_seed_offset - 1)
        export_checkpoint(ckpt, out)
    return out


def write_skipped(params: Params, suite: str, trial: int, out_dir: str | Path) -> None:
    """Mark trial slot ``trial`` of ``suite``, which the active profile leaves unused, with ``skipped.json``."""
    reason = (f"profile {params.profile!r} runs no {suite} episodes" if params.episodes(suite) == 0
              else f"profile {params.profile!r} runs {len(params.budget.seeds)} trials")
    write_json(Path(out_dir) / "skipped.json", {"trial": trial, "profile": params.profile, "reason": reason})


def record_video(checkpoint_file: Path, path: Path, seed: int, size: tuple[int, int] = (200, 320)) -> Path:
    """An evaluation video of a run's final policy: mean action, reset seed ``seed``, written to ``path``.

    Frames are rendered by the environment (VISTA: the full synthesized frame with the obstacle; Racecar: the
    chase camera), downscaled to ``size`` and written as MP4 (small enough to commit with the run).
    """
    import cv2

    episode = rollout(checkpoint_file, seed=seed)
    frames = [cv2.resize(f, (size[1], size[0]), interpolation=cv2.INTER_AREA) for f in episode.frames]
    return write_video(frames, path, fps=15.0)


def plot_run(run_dir: Path | None) -> None:
    """Training and evaluation return per episode of one run (nothing for a skipped slot)."""
    if run_dir is None:
        print("skipped: this profile runs fewer trials")
        return
    import matplotlib.pyplot as plt
    import pandas as pd

    df = pd.read_csv(Path(run_dir) / "episodes.csv")
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(df["episode"], df["train_return"], label="train", alpha=0.6)
    ax.plot(df["episode"], df["eval_return"], label="evaluation (mean action)")
    ax.set(xlabel="episode", ylabel="cumulative reward", title=Path(run_dir).parent.name)
    ax.legend()
    plt.show()
