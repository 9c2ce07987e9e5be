"""Training by the paper's Algorithm 1, for the command line and for notebooks.

Example (a pipeline notebook):
    >>> from avlib import config, train
    >>> params = config.load()
    >>> exp = params.experiments.vista[2]                      # ppo-cnn, lr 5e-5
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
                   progress: bool = True) -> Path:
    """Train one configuration of the protocol (an entry of ``params.experiments.<suite>``) for one seed.

    The environment is ``params.envs.<suite>.id`` with the observation ``experiment.model`` needs; the
    episode budget is the active profile's unless ``episodes`` is given. Resumes a run already in
    ``out_dir`` by default, so re-executing a notebook continues instead of failing.

    Args:
        params: the experiment parameters.
        suite: ``vista`` or ``racecar``.
        experiment: the (algo, model, lr) configuration.
        seed: the run's seed.
        out_dir: the run folder.
        device: ``auto``, ``cpu`` or ``cuda``.
        resume: continue a run already in ``out_dir``.
        traces: VISTA trace folders (default the hard trace).
        episodes: override the profile's budget.
        env_overrides: ``gymnasium.make`` arguments merged over the defaults (e.g. ``trace_paths``).
        progress: show a tqdm bar.

    Returns:
        The path of the run's ``episodes.csv``.
    """
    if suite not in ("vista", "racecar"):
        raise ValueError(f"suite {suite!r} is not allowed; choose vista or racecar")
    env_id = getattr(params.envs, suite).id
    spec = run_spec(params, env_id, experiment.algo, experiment.model, seed, episodes=episodes, traces=traces,
                    lr=experiment.lr, env_kwargs=env_overrides)
    return train(spec, out_dir, device=device, resume=resume, progress=progress)
