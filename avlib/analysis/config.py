"""Settings of the analysis (Table 1 and the statistics beyond the paper).

A plain dataclass with validated ranges, read from the ``analysis:`` key of ``params.yaml``;
:func:`avlib.analysis.pipeline.analyze` takes one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from avlib.names import suite_title, suites_title
from avlib.schema import ParamsError, bounded, from_data, quote

DEFAULT_BAR_KEY = "default"
"""Key of :attr:`AnalysisConfig.convergence_bar` used for a suite that has no bar of its own."""


@dataclass
class AnalysisConfig:
    """How final performance, curves and confidence intervals are computed."""

    last_k: int = bounded(20, 1, 100000, doc="final performance = mean eval return over the last K episodes of a run")
    rolling_window: int = bounded(20, 1, 10000, doc="window of the trailing rolling mean (figures, convergence)")
    paper_rolling_window: int = bounded(10, 1, 10000, doc="window of the trailing rolling mean of the paper's VISTA "
                                        "figures (Figures 2 and 1 left): the authors' 10 rows")
    convergence_bar: dict[str, float] = bounded({}, None, None,
                                                doc="cumulative eval reward that counts as converged, per suite")
    """Convergence bar per suite (runs folder name); a ``default`` key, if given, serves every other suite. A
    params file gives each suite's bar in ``suites.<suite>.convergence_bar`` (:class:`avlib.config.Params` fills
    this field from them), never here.

    The paper's bar of 100 is a VISTA return. A bar on another reward scale is set to the same fraction of
    what a scripted driver scores on that suite: VISTA's scripted lane follower scores a mean of 143.6 on the
    obstacle task (20 episodes), so 100 is 0.696 of it; the Racecar pure-pursuit driver
    (``avlib.envs.racecar.driver``) scores 56.65 on the default ``avlib/RacecarLane-v0`` (austria track, one
    lap finished in 2487 of 3000 steps, the same on every reset seed; at most 68.37, the track length), so the
    Racecar bar is 0.696 x 56.65 = 39.4. A single bar of 100 for Racecar could never be reached. Runs with the
    well-posed VISTA reward (suite ``vista_well_posed``): the lane follower scores 254.6 there (same 20
    episodes, ``avlib bench readings``), so 0.696 x 254.6 = 177.2.
    """
    incomplete: Literal["common", "exclude"] = "common"
    """What to do with a configuration's incomplete runs (fewer rows than ``run.json``'s ``episodes``, or a
    ``status`` other than ``complete``, e.g. ``diverged`` or ``running``).

    ``common`` (default) keeps every run and analyses all runs of the configuration on the episodes they all
    have; ``exclude`` drops the incomplete runs and analyses the complete ones. Either way each trial mean
    averages the same runs at every episode. ``common`` is the default because a run that diverged or stopped
    is a result of the method: dropping it would report only the trials that went well (survivorship bias),
    while shortening the curves is visible in Table 1's ``basis`` column.
    """
    bootstrap_reps: int = bounded(5000, 100, 1_000_000, doc="bootstrap resamples for every confidence interval")
    bootstrap_seed: int = bounded(0, 0, 2**31 - 1, doc="seed of the bootstrap generator (CIs are deterministic)")
    confidence: float = bounded(0.95, 0.5, 1.0, hi_open=True, doc="coverage of the confidence intervals")
    spread: Literal["minmax", "std"] = "minmax"
    """Band drawn around the mean curve: range over trials (``minmax``) or mean +- one std (``std``)."""
    comparisons: dict[str, list[str]] = bounded(
        {}, None, None, doc="suites analysed together: P(improvement) across them and one figure each")
    """Suites whose runs are compared with each other, by comparison name: the improvement table adds P(X > Y)
    for every pair of configurations from different suites of a comparison (as the row's ``suite``, the
    comparison's name), and the figures add ``compare_<name>`` with all their configurations. Suites of a
    comparison must train on one task with the same overrides, budget and convergence bar
    (:class:`avlib.config.Params` checks it), so their scores are on one scale: e.g. the on-policy CNN rows
    of ``vista_well_posed`` against the off-policy rows of ``vista_off_policy``, kept in separate suites so that
    neither changes the other's tables."""

    suite_titles: dict[str, str] = field(default_factory=dict)
    """Display name per suite. Like :attr:`convergence_bar`, :class:`avlib.config.Params` fills it from
    ``suites.<suite>.title``; a params file never sets it here."""
    substitutes: dict[str, dict[str, str]] = field(default_factory=dict)
    """Per suite, the configurations that run one of avlib's networks in place of another, and the network each
    stands in for (``{"vista": {"ppo-cnn": "cnn_authors"}}``): every table and figure labels them.
    :class:`avlib.config.Params` fills it from ``experiments[*].substitute_for``; a params file never sets it here."""
    row_logs: dict[str, str] = field(default_factory=dict)
    """Per suite, what a row of its runs' ``episodes.csv`` logs (``protocol.rows`` under the suite's overrides:
    ``evaluation`` or ``authors``), for the figures' axes; a suite missing here logs ``evaluation``.
    :class:`avlib.config.Params` fills it; a params file never sets it here."""

    def __post_init__(self) -> None:
        for name, suites in self.comparisons.items():
            if len(set(suites)) < 2:
                raise ParamsError(f"comparisons.{name}: {quote(suites)} must name at least two different suites")

    def bar(self, suite: str) -> float:
        """The convergence bar of ``suite`` (see :func:`suite_bar`)."""
        return suite_bar(self.convergence_bar, suite)

    def substitute_of(self, suite: str, config: str) -> str | None:
        """The network ``config`` of ``suite`` stands in for, or ``None`` (see :func:`substitute_of`)."""
        return substitute_of(self.substitutes, self.comparisons, suite, config)

    def titles(self) -> dict[str, str]:
        """Display names of the suites and of the comparisons (``A vs B``), by name."""
        return titles_of(self.suite_titles, self.comparisons)


def titles_of(suite_titles: Mapping[str, str], comparisons: Mapping[str, list[str]]) -> dict[str, str]:
    """Display names of suites (their ``title``) and of comparisons (their suites' titles joined by ``vs``)."""
    return {**suite_titles, **{name: suites_title(suites, suite_titles) for name, suites in comparisons.items()}}


def substitute_of(substitutes: Mapping[str, Mapping[str, str]], comparisons: Mapping[str, list[str]], suite: str,
                  config: str) -> str | None:
    """The network ``config`` of ``suite`` stands in for (:attr:`AnalysisConfig.substitutes`), or ``None``; for a
    comparison (its name as the suite), that of the first of its suites with a configuration of that name."""
    for name in comparisons.get(suite, [suite]):
        if config in substitutes.get(name, {}):
            return substitutes[name][config]
    return None


def suite_bar(bars: Mapping[str, float], suite: str) -> float:
    """The convergence bar of ``suite``: its own entry, else the ``default`` entry.

    Raises:
        KeyError: ``bars`` has neither, with the line to add to ``params.yaml``.
    """
    if suite in bars:
        return float(bars[suite])
    if DEFAULT_BAR_KEY in bars:
        return float(bars[DEFAULT_BAR_KEY])
    raise KeyError(f"convergence bar: none for suite {suite!r} (bars for {', '.join(bars)}); add suite {suite!r} "
                   "with its convergence_bar (on that suite's reward scale) to params.yaml's suites")


def bars_text(bars: Mapping[str, float], titles: Mapping[str, str]) -> str:
    """The bars as one phrase, e.g. ``VISTA 100, Racecar 39.4`` (``titles``: the suites' display names)."""
    return ", ".join(f"{suite_title(suite, titles) if suite != DEFAULT_BAR_KEY else 'other suites'} {bar:g}"
                     for suite, bar in bars.items())


def from_params(params: object | None = None, **overrides: object) -> tuple[AnalysisConfig, dict[tuple[str, str], float]]:
    """Analysis settings and Table 1 learning rates from :class:`avlib.config.Params`, with overrides.

    ``params.analysis`` gives the settings (its bars are the suites'), ``params.experiments`` the learning rate
    per ``(suite, config)``;
    keyword ``overrides`` that are not ``None`` win over all of them, except ``convergence_bar``, whose
    entries are merged into the suites' bars (``{"racecar": 30.0}`` changes only Racecar's).

    Returns:
        The validated settings and the learning rates.
    """
    from dataclasses import asdict

    values: dict = {}
    lrs: dict[tuple[str, str], float] = {}
    if params is not None:
        values |= asdict(getattr(params, "analysis", AnalysisConfig()))
        lrs = {(exp.suite, exp.name): exp.lr for exp in params.all_experiments()}  # type: ignore[attr-defined]
    bars = overrides.pop("convergence_bar", None)
    if bars:
        values["convergence_bar"] = dict(values.get("convergence_bar") or AnalysisConfig().convergence_bar) | dict(bars)
    values |= {k: v for k, v in overrides.items() if v is not None}
    return from_data(AnalysisConfig, values, "analysis"), lrs
