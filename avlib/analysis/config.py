"""Settings of the analysis (Table 1 and the statistics beyond the paper).

A plain dataclass with validated ranges, so it can later sit under an ``analysis:`` key of
``params.yaml`` unchanged; :func:`avlib.analysis.pipeline.analyze` takes one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from avlib.schema import bounded


@dataclass
class AnalysisConfig:
    """How final performance, curves and confidence intervals are computed."""

    last_k: int = bounded(20, 1, 100000, doc="final performance = mean eval return over the last K episodes of a run")
    rolling_window: int = bounded(20, 1, 10000, doc="window of the trailing rolling mean (figures, convergence)")
    convergence_bar: float = bounded(100.0, None, None, doc="cumulative eval reward that counts as converged (paper)")
    bootstrap_reps: int = bounded(5000, 100, 1_000_000, doc="bootstrap resamples for every confidence interval")
    bootstrap_seed: int = bounded(0, 0, 2**31 - 1, doc="seed of the bootstrap generator (CIs are deterministic)")
    confidence: float = bounded(0.95, 0.5, 1.0, hi_open=True, doc="coverage of the confidence intervals")
    spread: Literal["minmax", "std"] = "minmax"
    """Band drawn around the mean curve: range over trials (``minmax``) or mean +- one std (``std``)."""


def from_params(params: object | None = None, **overrides: object) -> tuple[AnalysisConfig, dict[tuple[str, str], float]]:
    """Analysis settings and Table 1 learning rates from :class:`avlib.config.Params`, with overrides.

    ``params.analysis`` gives the settings, ``params.experiments`` the learning rate per ``(suite, config)``;
    keyword ``overrides`` that are not ``None`` win over all of them.

    Returns:
        The validated settings and the learning rates.
    """
    from dataclasses import asdict

    from avlib.schema import from_data

    values: dict = {}
    lrs: dict[tuple[str, str], float] = {}
    if params is not None:
        values |= asdict(getattr(params, "analysis", AnalysisConfig()))
        experiments = params.experiments  # type: ignore[attr-defined]
        lrs = {(suite, exp.name): exp.lr for suite in ("vista", "racecar") for exp in getattr(experiments, suite, [])}
    values |= {k: v for k, v in overrides.items() if v is not None}
    return from_data(AnalysisConfig, values, "analysis"), lrs
