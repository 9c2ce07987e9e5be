"""What the pipeline notebooks call: one function per DVC stage, plus small display helpers.

The notebooks stay thin (a parameters cell, one call, a plot); everything they do lives here so it is
tested like the rest of the package. Each stage function takes the validated :class:`~avlib.config.Params`
and explicit paths, so a stage is a pure function of its declared parameters and inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from avlib import paths
from avlib.io import write_json

if TYPE_CHECKING:
    import pandas as pd

    from avlib.config import Params


# --- trace_prep -------------------------------------------------------------------------------------------------

def prepare_traces(params: Params, out_dir: str | Path) -> list[Path]:
    """Stage ``trace_prep``: record the paper's traces into ``out_dir`` and validate real ones in ``data/traces/raw``."""
    from avlib.envs.vista.recorder import prepare_traces as record_all

    return record_all(params, Path(out_dir))


def trace_table(traces: list[Path]) -> pd.DataFrame:
    """One row per trace folder: frames, duration, length and good segments (as ``avlib traces check`` prints)."""
    import pandas as pd

    from avlib.envs.vista.trace import Trace

    rows = [{"trace": p.name, **Trace.load(p).summary()} for p in traces]
    return pd.DataFrame(rows)


def hard_trace(params: Params) -> Path:
    """The trace every VISTA experiment trains on (the paper's 5:46 PM trace, low sun in the frame)."""
    return paths.SYNTHETIC_TRACES / params.traces.hard_trace


# --- train_vista / train_racecar --------------------------------------------------------------------------------

def train_trial(params: Params, suite: str, algo: str, model: str, lr: float, trial: int, out_dir: str | Path,
                device: str = "auto") -> Path | None:
    """Stages ``train_vista`` / ``train_racecar``: trial slot ``trial`` of configuration ``<algo>-<model>``.

    Slot ``k`` trains with the active profile's ``k``-th seed. A profile with fewer seeds than slots leaves the
    remaining slots as a ``skipped.json`` marker (DVC's matrix is fixed; the analysis ignores such folders).

    Returns:
        The run folder, or ``None`` for a skipped slot.
    """
    from avlib.config import Experiment
    from avlib.train import run_experiment

    out = Path(out_dir)
    seed = params.seed_of_trial(trial)
    if seed is None:
        write_json(out / "skipped.json", {"trial": trial, "profile": params.profile,
                                          "reason": f"profile {params.profile!r} runs {len(params.budget.seeds)} trials"})
        return None
    experiment = Experiment(algo, model, float(lr))  # type: ignore[arg-type]
    env_overrides: dict[str, Any] = {}
    if suite == "vista":
        env_overrides["trace_paths"] = [str(hard_trace(params))]
    run_experiment(params, suite, experiment, seed, out, device=device, env_overrides=env_overrides)
    return out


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
class PaperOutputs:
    """What the ``paper`` stage wrote."""

    figures: list[Path] = field(default_factory=list)
    tables: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)
    readme: Path | None = None


def show_image(path: str | Path) -> None:
    """Display a PNG inline in a notebook."""
    from IPython.display import Image, display

    display(Image(filename=str(path)))
