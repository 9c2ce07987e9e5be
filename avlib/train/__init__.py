"""Training by the paper's Algorithm 1, for the command line and for notebooks.

Example (a pipeline notebook):
    >>> from avlib import config, train
    >>> params = config.load()
    >>> exp = params.experiment("vista", "ppo-cnn")            # lr 5e-5
    >>> train.run_experiment(params, "vista", exp, seed=0, out_dir="data/runs/vista/ppo-cnn/seed0")  # doctest: +SKIP
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from avlib.train.loop import Trainer, train
from avlib.train.spec import RunSpec, run_spec

if TYPE_CHECKING:
    from avlib.config import Experiment, Params

__all__ = ["RunSpec", "Trainer", "run_experiment", "run_spec", "train"]


def run_experiment(params: Params, suite: str, experiment: Experiment, seed: int, out_dir: str | Path,
                   device: str = "auto", resume: bool = True, traces: list[str | Path] | None = None,
                   episodes: int | None = None, env_overrides: dict[str, Any] | None = None,
                   progress: bool | str = True, checkpoint_path: str | Path | None = None) -> Path:
    """Train one configuration of the protocol (an entry of ``params.experiments``) of ``suite`` for one seed.

    The settings are the suite's (:meth:`~avlib.config.Params.for_suite`: its overrides merged in); the environment
    is the suite's task (the ``params.envs`` entry its experiments are listed under) with the observation
    ``experiment.model`` needs; the episode budget is the suite's for the
    active profile unless ``episodes`` is given. Resumes a run already in ``out_dir`` by default, so re-executing a
    notebook continues instead of failing.

    Args:
        params: the experiment parameters.
        suite: a key of ``params.suites`` (``vista``, ``vista_well_posed``, ``racecar``, ...).
        experiment: the (algo, model, lr) configuration.
        seed: the run's seed.
        out_dir: the run folder.
        device: ``auto``, ``cpu`` or ``cuda``.
        resume: continue a run already in ``out_dir``.
        traces: VISTA trace folders (default the hard trace).
        episodes: override the profile's budget.
        env_overrides: ``gymnasium.make`` arguments merged over the suite's task settings (e.g. ``trace_paths``).
        progress: ``True`` a tqdm bar, ``"lines"`` a plain line per checkpoint, ``False`` nothing.
        checkpoint_path: where the checkpoint lives (default ``out_dir/checkpoint.pt``).

    Returns:
        The path of the run's ``episodes.csv``.
    """
    task, view = params.task_of(suite), params.for_suite(suite)
    spec = run_spec(view, view.envs[task].id, experiment.algo, experiment.model, seed,
                    episodes=episodes or params.episodes(suite), traces=traces, lr=experiment.lr,
                    env_kwargs=env_overrides, task=task)
    return train(spec, out_dir, device=device, resume=resume, progress=progress, checkpoint_path=checkpoint_path)
