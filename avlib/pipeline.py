"""What the pipeline notebooks call: one function per DVC stage, plus small display helpers.

The notebooks stay thin (a parameters cell, one call, a plot); everything they do lives here so it is
tested like the rest of the package. Each stage function takes the validated :class:`~avlib.config.Params`
and explicit paths, so a stage is a pure function of its declared parameters and inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from avlib.io import write_json

if TYPE_CHECKING:
    import pandas as pd

    from avlib.config import Params


# --- trace_prep -------------------------------------------------------------------------------------------------

def trace_prep(params: Params, out_dir: str | Path) -> list[Path]:
    """Stage ``trace_prep``: record the paper's traces into ``out_dir`` and validate real ones in ``data/traces/raw``."""
    from avlib.envs.vista.recorder import prepare_traces

    return prepare_traces(params, Path(out_dir))


def trace_table(traces: list[Path]) -> pd.DataFrame:
    """One row per trace folder: frames, duration, length and good segments (as ``avlib traces check`` prints)."""
    import pandas as pd

    from avlib.envs.vista.trace import Trace

    rows = [{"trace": p.name, **Trace.load(p).summary()} for p in traces]
    return pd.DataFrame(rows)


# --- train_<task> ------------------------------------------------------------------------------------

def train_trial(params: Params, suite: str, algo: str, model: str, lr: float, trial: int, out_dir: str | Path,
                device: str = "auto") -> Path | None:
    """Stages ``train_<task>``: trial slot ``trial`` of configuration ``<algo>-<model>`` of ``suite``.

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

    from avlib import paths
    from avlib.config import Experiment
    from avlib.train import run_experiment
    from avlib.train.checkpoint import UnusableCheckpoint
    from avlib.train.weights import export_checkpoint

    out = Path(out_dir)
    seed = params.seed_of_run(suite, trial)
    if seed is None:
        write_skipped(params, suite, trial, out)
        return None
    torch.set_num_threads(params.protocol.threads)
    experiment = Experiment(suite, algo, model, float(lr))  # type: ignore[arg-type]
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
        record_video(ckpt, out / VIDEO, seed=params.protocol.eval_seed_offset - 1)
        export_checkpoint(ckpt, out)
    return out


def write_skipped(params: Params, suite: str, trial: int, out_dir: str | Path) -> None:
    """Mark trial slot ``trial`` of ``suite``, which the active profile leaves unused, with ``skipped.json``."""
    reason = (f"profile {params.profile!r} runs no {suite} episodes" if params.episodes(suite) == 0
              else f"profile {params.profile!r} runs {len(params.budget.seeds)} trials")
    write_json(Path(out_dir) / "skipped.json", {"trial": trial, "profile": params.profile, "reason": reason})


VIDEO = "eval.mp4"
"""The evaluation video a configuration's trial slot 0 writes into its run folder."""


def record_video(checkpoint_file: Path, path: Path, seed: int, size: tuple[int, int] = (200, 320)) -> Path:
    """An evaluation video of a run's final policy: mean action, reset seed ``seed``, written to ``path``.

    Frames are rendered by the environment (VISTA: the full synthesized frame with the obstacle; Racecar: the
    chase camera), downscaled to ``size`` and written as MP4 (small enough to commit with the run).
    """
    import cv2

    from avlib.rollout import rollout
    from avlib.video import write_video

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


# --- analysis / paper -------------------------------------------------------------------------------------------

@dataclass
class AnalysisView:
    """The analysis stage's result, as the notebook shows it."""

    table1: pd.DataFrame
    iqm: pd.DataFrame
    final: pd.DataFrame
    notes: list[str]


def analyze(params: Params, runs_dir: str | Path, out_dir: str | Path,
            baselines_dir: str | Path | None = None) -> AnalysisView:
    """Stage ``analysis``: Table 1 and the statistics beyond it, from every run under ``runs_dir``.

    ``baselines_dir`` (``data/baselines``) adds the baseline policies' returns; ``None`` leaves them out.
    """
    from avlib.analysis import analyze as run_analysis
    from avlib.analysis.config import from_params

    cfg, lrs = from_params(params)
    result = run_analysis(runs_dir, out_dir, cfg, lrs=lrs, figures=False,  # the paper stage draws the figures
                          baselines_dir=baselines_dir)
    return AnalysisView(result.tables["table1"], result.tables["final_iqm"], result.final, result.notes)


@dataclass
class PaperOutputs:
    """What the ``paper`` stage wrote."""

    readme: Path
    figures: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)


def copy_videos(params: Params, runs_dir: Path, out_dir: Path) -> list[Path]:
    """``<suite>-<config>.mp4`` in ``out_dir``: each configuration's evaluation video, from its trial slot 0."""
    from avlib.io import atomic_open

    videos = []
    for exp in params.all_experiments():
        src = runs_dir / exp.suite / exp.name / "trial0" / VIDEO
        if src.is_file():
            dst = out_dir / f"{exp.suite}-{exp.name}.mp4"
            with atomic_open(dst, "wb") as fh:
                fh.write(src.read_bytes())
            videos.append(dst)
    return videos


def make_paper(params: Params, runs_dir: str | Path, analysis_dir: str | Path, out_dir: str | Path) -> PaperOutputs:
    """Stage ``paper``: each configuration's evaluation video (recorded by its training stage), then figures, tables
    and the README."""
    from avlib.analysis.paper import build_paper

    out = Path(out_dir)
    videos = copy_videos(params, Path(runs_dir), out / "videos")
    readme = build_paper(analysis_dir, out)
    return PaperOutputs(readme, sorted((out / "figures").glob("*.png")), videos)


def show_image(path: str | Path) -> None:
    """Display a PNG inline in a notebook."""
    from IPython.display import Image, display

    display(Image(filename=str(path)))
