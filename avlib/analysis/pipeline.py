"""The analysis stage: from a folder of runs to every table, statistic, metrics file and figure.

:func:`analyze` is what ``avlib analyze RUNS --out DIR`` and the ``30_analysis`` notebook call. Besides
the files it writes ``tables/manifest.json``, the index the paper README is generated from.

Layout of the output folder (``data/analysis`` in the pipeline)::
    tables/       table1.{csv,md,tex}, final_iqm, improvement, trend, convergence, driving, claims (.csv + .md),
                  baselines (.csv + .md, when a baselines folder is given),
                  final_scores.csv (per run), curves_<suite>.csv (wide), manifest.json
    metrics.json  headline numbers per configuration (``dvc metrics show``)
    curves.csv    trial-mean eval return per (suite, config, episode) (``dvc plots show``, y = eval_return_mean)
    figures/      figure2, figure1_left, figure3 (.png + .pdf), unless ``figures=False``

The outputs are written all or nothing: everything is built in a hidden temporary folder inside the output
folder and then swapped in (:data:`OUTPUTS`), so a failure (disk full, an error in a table) leaves the previous
analysis intact, and no file of an earlier analysis survives a new one. Other files in the folder are left alone.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from avlib.analysis import baselines, basis, claims, comparisons, load, substitutes, summary, tables
from avlib.analysis.config import AnalysisConfig
from avlib.analysis.figures import draw_from_settings
from avlib.folders import make_temporary, swap_in
from avlib.io import OutputError, atomic_open, output_error, write_json, write_text
from avlib.schema import ParamsError

TABLES = {
    "table1": ("Table 1", "Pearson r of episode vs trial-averaged eval reward (the paper's statistic)"),
    "final_iqm": ("beyond the paper", "IQM of final performance with stratified-bootstrap CIs"),
    "improvement": ("beyond the paper", "probability of improvement P(X > Y) between configurations of a suite, and "
                    "between those of different suites of a comparison (its name as the suite: analysis.comparisons)"),
    "trend": ("beyond the paper", "trend tests: Pearson (naive, effective n), Spearman, Mann-Kendall (Hamed-Rao)"),
    "convergence": ("beyond the paper", "first episode from which the rolling mean stays at or above the bar"),
    "driving": ("beyond the paper", "track completion, terminal causes (pass and crash rates), collisions per km and "
                "steps to success (eval episodes)"),
    "claims": ("claims of the paper", "each claim of the paper checked against the runs: statistic, CI, verdict"),
    "baselines": ("beyond the paper", "zero-action and scripted baseline policies on the evaluation seeds "
                                      "(mean return with bootstrap CIs, steps, completion, terminal causes)"),
}
"""Each table: where it sits relative to the paper, and what it holds (``baselines`` only when given)."""
OUTPUTS = ("tables", "figures", "metrics.json", "curves.csv")
"""The entries of the output folder an analysis owns: all replaced together by each analysis."""


@dataclass
class Analysis:
    """Everything :func:`analyze` computed (the same numbers it wrote)."""

    runs: pd.DataFrame
    """The analysed episodes: the loaded runs after the incomplete-run rule (:mod:`avlib.analysis.basis`)."""
    curves: pd.DataFrame
    tables: dict[str, pd.DataFrame]
    final: pd.DataFrame
    metrics: dict
    figures: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    basis: pd.DataFrame = field(default_factory=pd.DataFrame)
    """Per configuration: trials and episodes analysed, and how incomplete runs were treated."""
    baselines: pd.DataFrame | None = None
    """The validated baseline episodes, when a baselines folder was given."""

    @property
    def table1(self) -> pd.DataFrame:
        """The paper's Table 1."""
        return self.tables["table1"]

    @property
    def iqm(self) -> pd.DataFrame:
        """IQM of final performance with CIs, per configuration."""
        return self.tables["final_iqm"]


def compute(runs: pd.DataFrame, cfg: AnalysisConfig, run_basis: pd.DataFrame,
            baseline_episodes: pd.DataFrame | None = None) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, pd.DataFrame]]:
    """Curves, final scores and every table from the analysed episodes (no file is written).

    Args:
        runs: the analysed episodes (:func:`avlib.analysis.basis.analysed_runs`).
        cfg: analysis settings.
        run_basis: the basis per configuration, for Table 1.
        baseline_episodes: validated baseline episodes (:func:`avlib.analysis.baselines.read_baselines`), or
            ``None``: they add the ``baselines`` table and marked rows of ``final_iqm``.
    """
    curve = summary.curves(runs, cfg.rolling_window)
    final = summary.ordered(summary.final_scores(runs, cfg.last_k))
    out = {
        "table1": summary.table1(runs, curve, run_basis, cfg),
        "final_iqm": _final_iqm(final, cfg, baseline_episodes),
        "improvement": pd.concat([summary.improvement_table(final, cfg), comparisons.improvement_rows(final, cfg)],
                                 ignore_index=True),
        "trend": summary.trend_table(curve),
        "convergence": summary.convergence_table(runs, curve, cfg),
        "driving": summary.driving_table(runs, final),
    }
    out = {name: substitutes.annotate(df if name == "improvement" else summary.ordered(df), cfg)
           for name, df in out.items()}
    out["claims"] = claims.claims_table(out)
    if baseline_episodes is not None:
        out["baselines"] = baselines.baselines_table(baseline_episodes, cfg)
    return curve, final, out


def _final_iqm(final: pd.DataFrame, cfg: AnalysisConfig, baseline_episodes: pd.DataFrame | None) -> pd.DataFrame:
    """The final-performance table, with the baselines' rows (kind ``baseline``) after each suite's configurations."""
    trained = summary.iqm_table(final, cfg)
    if baseline_episodes is None:
        return trained
    out = pd.concat([trained, baselines.final_rows(baseline_episodes, cfg)], ignore_index=True)
    out["k"] = out["k"].astype("Int64")  # a baseline has no last-K window
    return out


def _clean(value: object) -> object:
    """JSON-safe scalar: numpy to Python, NaN to null."""
    if value is pd.NA:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def metrics(tabs: dict[str, pd.DataFrame]) -> dict:
    """One flat dict of headline numbers per ``<suite>/<config>`` (``dvc metrics show``)."""
    picks = {"table1": {"pearson_r": "pearson_r", "p_value": "pearson_p", "trials": "trials", "episodes": "episodes"},
             "final_iqm": {"iqm": "iqm_final", "ci_low": "iqm_ci_low", "ci_high": "iqm_ci_high", "k": "final_k"},
             "trend": {"spearman_rho": "spearman_rho", "mk_tau": "mk_tau", "mk_p_hamed_rao": "mk_p_hamed_rao",
                       "pearson_p_neff": "pearson_p_neff"},
             "convergence": {"episode": "convergence_episode", "runs_converged": "runs_converged"},
             "driving": {"completion_mean": "completion_mean", "collisions_per_km": "collisions_per_km"}}
    out: dict[str, dict] = {}
    for name, cols in picks.items():
        rows = tabs[name]
        if "kind" in rows:
            rows = rows[rows["kind"] == summary.TRAINED]  # baselines are reference lines, not configurations
        for _, row in rows.iterrows():
            entry = out.setdefault(f"{row['suite']}/{row['config']}", {})
            entry |= {key: _clean(row[col]) for col, key in cols.items()}
    return out


def _write_csv(df: pd.DataFrame, path: Path) -> None:
    with atomic_open(path) as fh:
        df.to_csv(fh, index=False)


def _columns(name: str, df: pd.DataFrame) -> list:
    if name == "baselines":
        return tables.baselines_columns(df)
    return {"table1": tables.TABLE1_COLUMNS, "final_iqm": tables.IQM_COLUMNS, "improvement": tables.IMPROVEMENT_COLUMNS,
            "trend": tables.TREND_COLUMNS, "convergence": tables.CONVERGENCE_COLUMNS,
            "claims": tables.CLAIMS_COLUMNS}.get(name) or tables.driving_columns(df)


def write_tables(tabs: dict[str, pd.DataFrame], out: Path, titles: Mapping[str, str]) -> dict[str, list[str]]:
    """Each table as CSV and Markdown (Table 1 also as LaTeX; ``titles``: the suites' display names there);
    returns the file names per table."""
    files: dict[str, list[str]] = {}
    for name, df in tabs.items():
        _write_csv(df, out / f"{name}.csv")
        write_text(out / f"{name}.md", tables.markdown(substitutes.labelled(df), _columns(name, df), titles))
        files[name] = [f"{name}.csv", f"{name}.md"]
    write_text(out / "table1.tex", tables.table1_latex(tabs["table1"], titles))
    files["table1"].append("table1.tex")
    return files


CURVE_COLUMNS = {"mean": "eval_return_mean", "rolling": "eval_return_rolling", "std": "eval_return_std",
                 "min": "eval_return_min", "max": "eval_return_max"}
"""Columns of ``curves.csv`` (the trial statistics of :func:`avlib.analysis.summary.curves`, renamed)."""


def write_curves(curve: pd.DataFrame, out: Path) -> list[str]:
    """The plots CSV ``curves.csv`` (long) and one wide ``tables/curves_<suite>.csv`` per suite."""
    long = curve.rename(columns=CURVE_COLUMNS)[["suite", "config", "episode", *CURVE_COLUMNS.values(), "n_seeds"]]
    _write_csv(long, out / "curves.csv")
    names = ["curves.csv"]
    for suite, s in long.groupby("suite", sort=False):
        # DVC plots cannot split a long table by a column; a wide file per suite gives one line per config.
        wide = s.pivot(index="episode", columns="config", values="eval_return_mean")
        wide = wide[list(dict.fromkeys(s["config"]))].reset_index()
        _write_csv(wide, out / "tables" / f"curves_{suite}.csv")
        names.append(f"tables/curves_{suite}.csv")
    return names


def read_curves(analysis_dir: str | Path) -> pd.DataFrame:
    """``curves.csv`` back in the form :mod:`avlib.plots` draws (inverse of :func:`write_curves`)."""
    path = Path(analysis_dir) / "curves.csv"
    if not path.exists():
        raise FileNotFoundError(f"{path}: missing; run `avlib analyze RUNS --out {analysis_dir}` first")
    return pd.read_csv(path).rename(columns={v: k for k, v in CURVE_COLUMNS.items()})


def analyze(runs_root: str | Path, out_dir: str | Path, cfg: AnalysisConfig | None = None,
            lrs: dict[tuple[str, str], float] | None = None, figures: bool = True,
            baselines_dir: str | Path | None = None) -> Analysis:
    """Load the runs under ``runs_root`` and write every analysis output into ``out_dir``.

    Args:
        runs_root: folder of ``<suite>/<algo>-<model>/seed<k>/episodes.csv`` runs.
        out_dir: output folder (created); the outputs of an earlier analysis in it are replaced all together.
        cfg: analysis settings (defaults: last 20 episodes, window 20, bars VISTA 100 and Racecar 39.4, incomplete
            runs analysed on common episodes, 5000 resamples, seed 0).
        lrs: learning rate per ``(suite, config)`` for runs whose ``run.json`` lacks one.
        figures: also draw the paper's figures into ``out_dir/figures`` (the ``paper`` stage draws its own copy
            from ``curves.csv`` with :func:`avlib.analysis.paper.build_paper`).
        baselines_dir: folder of ``<suite>.csv`` baseline episodes (``data/baselines``), or ``None`` for none.

    Returns:
        The computed tables, curves and metrics.
    """
    cfg = cfg or AnalysisConfig()
    out = Path(out_dir)
    loaded = load.load_runs(runs_root, lrs)
    for suite in loaded.episodes["suite"].unique():
        try:
            cfg.bar(suite)
        except KeyError as exc:  # one line before any computing, not a traceback half-way through it
            raise ParamsError(f"{runs_root}: {exc.args[0]}") from None
    analysed = basis.analysed_runs(loaded.episodes, loaded.runs, cfg.incomplete)
    baseline_episodes = baselines.read_baselines(baselines_dir) if baselines_dir is not None else None
    curve, final, tabs = compute(analysed.episodes, cfg, analysed.table, baseline_episodes)
    result = Analysis(analysed.episodes, curve, tabs, final, metrics(tabs), [], loaded.notes + analysed.notes,
                      analysed.table, baseline_episodes)
    try:
        _publish(result, cfg, out, figures, int(len(loaded.runs)))
    except OSError as exc:  # creating the temporary folder or swapping it in (the files raise OutputError)
        raise output_error(out / OUTPUTS[0], exc) from None
    return result


def _publish(result: Analysis, cfg: AnalysisConfig, out: Path, figures: bool, runs_loaded: int) -> None:
    """Write every output into a temporary folder inside ``out``, then swap the :data:`OUTPUTS` in together."""
    tmp = make_temporary(out, "analysis")
    try:
        _write_outputs(result, cfg, tmp, figures, runs_loaded)
        swap_in(tmp, out, OUTPUTS)
    except OutputError as exc:  # name the output, not its temporary stand-in
        raise OutputError(str(exc).replace(str(tmp), str(out))) from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for fig in result.figures:
        fig.files = [out / f.relative_to(tmp) for f in fig.files]


def _write_outputs(result: Analysis, cfg: AnalysisConfig, out: Path, figures: bool, runs_loaded: int) -> None:
    """Every output file of ``result`` into ``out`` (a fresh folder); adds the figures and their notes to it."""
    tabs = result.tables
    files = write_tables(tabs, out / "tables", cfg.titles())
    _write_csv(result.final, out / "tables" / "final_scores.csv")
    curve_files = write_curves(result.curves, out)
    write_json(out / "metrics.json", result.metrics)
    result.figures = draw_from_settings(result.curves, out / "figures", asdict(cfg), tabs.get("baselines")) \
        if figures else []
    missing = sorted({c for f in result.figures for c in f.missing})
    result.notes += [f"figures: no runs for {', '.join(missing)} (skipped)"] if missing else []
    manifest = {
        "settings": asdict(cfg),
        "tables": [{"name": n, "paper_ref": TABLES[n][0], "title": TABLES[n][1], "files": files[n]} for n in TABLES
                   if n in tabs],
        "data": {"final_scores": ["tables/final_scores.csv"], "curves": curve_files, "metrics": ["metrics.json"]},
        "configs": [f"{s}/{c}" for s, c in tabs["table1"][["suite", "config"]].itertuples(index=False)],
        "runs": int(result.runs.groupby(["suite", "config", "seed"]).ngroups),
        "runs_loaded": runs_loaded,
        "notes": result.notes,
    }
    write_json(out / "tables" / "manifest.json", manifest)
