"""The Markdown of ``paper/README.md``, assembled from the analysis outputs (tables are embedded verbatim)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from avlib.analysis.claims import NOT_RUN, RULE_TEXT
from avlib.analysis.config import bars_text, titles_of
from avlib.analysis.published import OTHER_READINGS, TABLE1_SUITE
from avlib.analysis.tables import fmt_budget, fmt_ci, fmt_converged, fmt_count, fmt_num
from avlib.analysis.transfer import pooled_transfer
from avlib.names import config_title, suite_title
from avlib.spread import SPREAD_TEXT
from avlib.wording import counted

INCOMPLETE_TEXT = {
    "common": "every run counts, and all runs of a configuration are analysed on the episodes they all have",
    "exclude": "incomplete runs are left out, and the complete ones are analysed on the episodes they all have",
}
"""What ``analysis.incomplete`` does, for the README (Table 1's basis column says what it did per row)."""

READING_TABLE1 = (
    "PC is Pearson's r between the episode number and the evaluation reward averaged over the trials, as in the "
    "paper. It measures how linear the trend is, not how well the car drives (an early plateau gives r near 0), "
    "and its p-value assumes independent episodes, which successive evaluations of a slowly changing policy are "
    "not. The trend table therefore adds a Pearson p-value on an effective sample size (lag-1 autocorrelation "
    "of the residuals) and Mann-Kendall with the Hamed-Rao correction; final performance is compared by IQM "
    "with stratified-bootstrap CIs and by the probability of improvement.")

READING_BASELINES = (
    "The baselines are reference policies evaluated on the protocol's evaluation seeds, not trained "
    "configurations: a zero action (steering straight) and a scripted driver. They appear as rows of kind "
    "`baseline` in the final-performance table (IQM and mean over evaluation episodes) and as reference lines "
    "in the figures, never in Table 1, the improvement table or the trend tests.")


TABLE1_CI_TEXT = (
    "The CI on PC is a percentile bootstrap over trials: the trials are drawn with replacement as many times as "
    "there are, their curves averaged per row and r recomputed, as the authors computed it (row index against the "
    "raw mean over the trials); \"Paper's PC in CI\" says whether the paper's value lies inside it. With 4 trials "
    "there are only 35 distinct resamples, so the interval is coarse; and a resample averages fewer distinct trials "
    "than all of them, so its mean curve is noisier and its r nearer 0: the interval leans toward 0, and the r of "
    "all trials can sit at its edge.")


def _suites_with_runs(manifest: dict) -> set[str]:
    """The suites the analysed runs belong to (``tables/manifest.json``'s ``configs``: ``<suite>/<config>``)."""
    return {entry.partition("/")[0] for entry in manifest.get("configs", [])}


def table1_status(manifest: dict, titles: dict[str, str]) -> list[str]:
    """What Table 1 is here: the rows of :data:`TABLE1_SUITE` (or, plainly, that it has no runs yet), and what each
    suite of another reading (:data:`OTHER_READINGS`) holds."""
    ran = _suites_with_runs(manifest)
    name = f"{suite_title(TABLE1_SUITE, titles)} (`{TABLE1_SUITE}`)"
    lines = [f"Table 1 of the paper is the rows of suite {name}: the paper's experiment as the authors' scripts ran "
             f"it (`params.yaml: suites.{TABLE1_SUITE}.overrides`)." if TABLE1_SUITE in ran else
             f"The suite {name}, Table 1 under the authors' protocol, has no runs yet: Table 1 is not reproduced "
             "here yet, its figures are empty and the claims on it are not run."]
    for suite, text in OTHER_READINGS.items():
        shown = ("; its rows below show the paper's numbers for comparison only." if suite in ran else
                 ". None of its runs were analysed here.")
        lines += ["", f"Suite {suite_title(suite, titles)} (`{suite}`) holds {text}{shown}"]
    return lines


def _made_by(name: str, stage: str, files: list[str]) -> str:
    listed = ", ".join(f"[`tables/{f}`](tables/{f})" for f in files) if files else f"`{name}`"
    return f"Made by stage `{stage}` (`avlib analyze`); files: {listed}."


def _section(title: str, analysis_dir: Path, name: str, stage: str, files: list[str]) -> list[str]:
    body = (analysis_dir / "tables" / f"{name}.md").read_text().rstrip()
    return [f"### {title}", "", _made_by(name, stage, files), "", body, ""]


def _claim_side(part: pd.Series, prefix: str, confidence: float) -> str:
    """One side of a claim's part: final IQM with CI, the budget behind it, and its convergence."""
    side = {col.removeprefix(prefix): value for col, value in part.items() if col.startswith(prefix)}
    config = part["x"] if prefix == "x_" else part["y"]
    substitute = side.get("substitute_for")
    title = config_title(config, substitute if isinstance(substitute, str) and substitute else None)
    return (f"{title}: final IQM {fmt_num(side['iqm'], 1)} "
            f"({fmt_ci(side['iqm_low'], side['iqm_high'], confidence)}; "
            f"{fmt_budget(side['trials'], side['episodes'], side['basis'])}; last {counted(side['k'], 'episode')} of "
            f"{counted(side['runs'], 'run')}), converged {fmt_converged(side['converged_at'])} "
            f"({fmt_count(side['runs_converged'])} of {counted(side['runs'], 'run')} on their own)")


def _claim_part(part: pd.Series, confidence: float, titles: dict[str, str]) -> str:
    """A part of a claim: its verdict, the statistic with its CI against the reference, and both sides."""
    head = f"{part['part']} ({suite_title(part['suite'], titles)}): **{part['verdict']}**"
    if part["verdict"] == NOT_RUN:
        return f"{head} ({part['note']})."
    bar = pd.isna(part["y"])
    digits = 1 if bar else 3
    reference = f"the convergence bar {part['reference']:g}" if bar else f"{part['reference']:g}"
    sides = [_claim_side(part, p, confidence) for p in (("x_",) if bar else ("x_", "y_"))]
    note = f" Note: {part['note']}." if isinstance(part["note"], str) and part["note"] else ""
    return (f"{head}; {part['statistic']} {fmt_num(part['value'], digits)} "
            f"({fmt_ci(part['ci_low'], part['ci_high'], confidence, digits)}) against {reference}. "
            + "; ".join(sides) + "." + note)


def _claims(analysis_dir: Path, files: list[str], stage: str, confidence: float, titles: dict[str, str]) -> list[str]:
    """The section "Claims of the paper": the verdict rule, then each claim's verdict and its parts, from ``claims.csv``."""
    table = pd.read_csv(analysis_dir / "tables" / "claims.csv")
    lines = ["## Claims of the paper", "", _made_by("claims", stage, files), "", RULE_TEXT, ""]
    for key, parts in table.groupby("claim", sort=False):
        claim = parts.iloc[0]
        lines.append(f"- **({key}) {claim['claim_text']}: {claim['claim_verdict']}.** The paper: \"{claim['quote']}\"")
        lines += [f"  - {_claim_part(part, confidence, titles)}" for _, part in parts.iterrows()]
    return lines + [""]


def _figures(figures: list[dict], paper_stage: str) -> list[str]:
    lines = ["## Figures", "", "| Paper | Figure | Files | Stage | Shows | Not run | Reference lines |",
             "|---|---|---|---|---|---|---|"]
    for fig in figures:
        files = ", ".join(f"[`{f}`]({f})" for f in fig["files"])
        lines.append(f"| {fig['paper_ref']} | {fig['title']} | {files} | `{paper_stage}` | "
                     f"{', '.join(fig['plotted']) or '—'} | {', '.join(fig['missing']) or '—'} | "
                     f"{', '.join(fig['references']) or '—'} |")
    lines.append("")
    for fig in figures:
        png = next((f for f in fig["files"] if f.endswith(".png")), None)
        if png and fig["plotted"]:
            lines += [f"![{fig['paper_ref']}: {fig['title']}]({png})", ""]
    return lines


def _transfer(transfer_dir: Path | None, analysis_dir: Path, confidence: float) -> list[str]:
    """The sim-to-sim section: the pooled result of ``avlib bench transfer`` and what it means for the numbers
    here (the gap between the simulators against the gaps between configurations that the claims compare)."""
    lines = ["## Sim-to-sim transfer: the trained policies in the real VISTA (beyond the paper)", ""]
    episodes_csv = transfer_dir / "episodes.csv" if transfer_dir is not None else None
    if episodes_csv is None or not episodes_csv.is_file():
        return lines + ["Not run yet: `avlib bench transfer RUN...` (after `make vista`) drives trained policies in "
                        "both simulators; its results go to `bench/transfer/`.", ""]
    where = Path("..") / transfer_dir.relative_to(transfer_dir.parents[1])
    table = pooled_transfer(pd.read_csv(episodes_csv))
    if table.empty:
        return lines + [f"`{episodes_csv}` holds no episodes driven in both simulators yet.", ""]
    runs = sorted(pd.read_csv(episodes_csv)["run"].unique())
    configs = sorted({Path(r).parent.name for r in runs})
    lines += [f"`avlib bench transfer` drove {len(runs)} final policies ({', '.join(configs)}; "
              f"[`summary.md`]({where.as_posix()}/summary.md) per policy, [`returns.png`]({where.as_posix()}/returns.png) "
              f"per episode) with the mean action on the same evaluation seeds and the same obstacle placements in "
              f"avlib's simulator and in VISTA 2.0.6. Pooled over policies (bootstrap stratified by policy, "
              f"{confidence:.0%} CI):", ""]
    for r in table.itertuples():
        lines.append(f"- avlib synthesis `{r.synthesis}`: {r.episodes} episodes of {r.policies} policies; mean "
                     f"return avlib {fmt_num(r.avlib_return, 1)}, VISTA {fmt_num(r.vista_return, 1)}; paired difference "
                     f"VISTA - avlib {fmt_num(r.difference, 1)} ({fmt_ci(r.difference_low, r.difference_high, confidence)}); "
                     f"the CI of {r.policies_difference_contains_0} of {r.policies} policies' own difference contains 0; "
                     f"same terminal cause in {r.terminal_agreement:.0%} of episodes; rank correlation of the policies' "
                     f"mean returns (Spearman) {fmt_num(r.rank_correlation, 2)}")
    trained = _trained_convention(runs, transfer_dir.parents[1])
    basis = table[table["synthesis"] == trained] if trained in set(table["synthesis"]) else table
    which = (f"the pooled difference's CI under `{trained}`, the convention the runs trained with"
             if trained is not None and len(basis) == 1 else "the widest CI bound of the pooled differences above")
    gap = float(max(basis["difference_high"].abs().max(), basis["difference_low"].abs().max()))
    iqm_csv = analysis_dir / "tables" / "final_iqm.csv"
    spread_text, comparable = "", None
    if iqm_csv.is_file():
        iqm = pd.read_csv(iqm_csv)
        iqm = iqm[(iqm["suite"] == "vista") & (iqm["kind"] == "trained")]
        if len(iqm) >= 2:
            spread = float(iqm["iqm"].max() - iqm["iqm"].min())
            comparable = gap >= spread
            spread_text = (f"The comparisons this README makes on VISTA rest on differences between configurations' "
                           f"final IQMs, which span {fmt_num(spread, 1)} here ({fmt_num(iqm['iqm'].min(), 1)} to "
                           f"{fmt_num(iqm['iqm'].max(), 1)}). ")
    rho = basis["rank_correlation"].min()
    ranking = ("the policies rank in the same order in both simulators" if rho == 1 else
               f"the policies' ranking is only partly preserved (Spearman {fmt_num(rho, 2)})")
    lines += ["", "What it means for the numbers here: on average, a policy's return in the real VISTA differs from "
              f"its return in avlib by at most about {fmt_num(gap, 1)} ({which}), and {ranking}. {spread_text}"
              + ("" if comparable is None else
                 "That gap is smaller than the differences between configurations, so the comparisons would most "
                 "likely come out the same in the real VISTA; absolute returns carry the gap. " if not comparable else
                 "That gap is as large as the differences between configurations, so a comparison made here could "
                 "come out differently in the real VISTA; read them as avlib's, not VISTA's. ")
              + "Limits: the final policies only (not learning curves), a few evaluation episodes per policy on one "
              "trace, the mean action.", ""]
    return lines


def _trained_convention(runs: list[str], root: Path) -> str | None:
    """The synthesis convention the runs trained with (their ``run.json``), if they all agree."""
    import json

    found = set()
    for run in runs:
        try:
            found.add(json.loads((root / run / "run.json").read_text())["spec"]["env_kwargs"]["synthesis"])
        except (OSError, ValueError, KeyError, TypeError):
            return None
    return found.pop() if len(found) == 1 else None


def render(analysis_dir: Path, manifest: dict, figures: list[dict], videos: list[str], headline: list[str],
           analysis_stage: str, paper_stage: str, transfer_dir: Path | None = None) -> str:
    """Assemble the README from the manifest, the Markdown tables and the headline sentences."""
    settings = manifest["settings"]
    titles = titles_of(settings.get("suite_titles", {}), settings.get("comparisons", {}))
    lines = [
        "# Paper outputs", "",
        f"Every file in this folder is a pipeline output: stage `{analysis_stage}` computes the tables and the curves "
        f"from the training runs; stage `{paper_stage}` copies the tables here, draws the figures from the curves, "
        f"copies the videos and writes this README. Regenerate with `make paper` (trains nothing) or "
        f"`dvc repro {paper_stage}`; do not edit by hand.", "",
        f"Runs analysed: {manifest['runs']}. Final performance = mean evaluation return over the last "
        f"{settings['last_k']} episodes of each run (fewer when runs are shorter); rolling window "
        f"{settings['rolling_window']} episodes ({settings['paper_rolling_window']} rows, the authors' window, in the "
        f"paper's VISTA figures: Figures 2 and 1 left); "
        f"convergence bar per suite: {bars_text(settings['convergence_bar'], titles)}; "
        f"incomplete runs (`analysis.incomplete: {settings['incomplete']}`): {INCOMPLETE_TEXT[settings['incomplete']]}; "
        f"{settings['bootstrap_reps']} bootstrap resamples (seed {settings['bootstrap_seed']}), "
        f"{settings['confidence']:.0%} intervals; figure band: {SPREAD_TEXT.get(settings['spread'], settings['spread'])}.", "",
        "## Key numbers", "", *table1_status(manifest, titles), "", *headline, "",
    ]
    claims = next((t for t in manifest["tables"] if t["name"] == "claims"), None)
    if claims:
        lines += _claims(analysis_dir, claims["files"], analysis_stage, settings["confidence"], titles)
    lines += _figures(figures, paper_stage)
    lines += ["## Tables", ""]
    for table in manifest["tables"]:
        if table is claims:
            continue  # its own section above
        title = f"{table['paper_ref']}: {table['title']}" if table["paper_ref"] != "beyond the paper" else \
            f"{table['title'][0].upper()}{table['title'][1:]} (beyond the paper)"
        lines += _section(title, analysis_dir, table["name"], analysis_stage, table["files"])
        if table["name"] == "table1":
            lines += [*table1_status(manifest, titles), "", TABLE1_CI_TEXT, "", READING_TABLE1, ""]
        if table["name"] == "baselines":
            lines += [READING_BASELINES, ""]
    lines += _transfer(transfer_dir, analysis_dir, settings["confidence"])
    lines += ["## Videos", ""]
    lines += [f"- [`{v}`]({v}) (stage `{paper_stage}`)" for v in videos] or ["No evaluation videos were rendered."]
    where = manifest.get("location", "the analysis folder")
    lines += ["", "## Metrics", "", f"`{where}/metrics.json`: headline numbers per configuration (`dvc metrics show`), "
              f"made by stage `{analysis_stage}`; `{where}/curves.csv` feeds `dvc plots show`.", ""]
    if manifest.get("notes"):
        lines += ["## Notes", "", *[f"- {n}" for n in manifest["notes"]], ""]
    return "\n".join(lines)
