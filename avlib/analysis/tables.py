"""Text renderings of the analysis tables: Markdown and LaTeX, with the paper's number formats.

Written by hand (no tabulate/jinja2) so the output is stable across library versions and diffs cleanly.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import pandas as pd

from avlib.names import suite_title
from avlib.wording import counted

Column = tuple[str, str, Callable[[object], str]]
"""(DataFrame column, header, formatter)."""


def fmt_num(value: object, digits: int = 3) -> str:
    """Fixed ``digits`` decimals; an em dash for a missing value."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return f"{float(value):.{digits}f}"


def fmt_p(value: object) -> str:
    """A p-value as the paper prints them: 0.0788, 0.006, 1.599e-06."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "—"
    p = float(value)
    return f"{p:.3e}" if 0 < p < 1e-3 else ("0" if p == 0 else f"{p:.3g}")


def fmt_lr(value: object) -> str:
    """A learning rate as the paper prints it: 5e-5."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "—"
    mantissa, _, exponent = f"{float(value):.0e}".partition("e")
    return f"{mantissa}e{int(exponent)}"


def fmt_episode(value: object) -> str:
    """A convergence episode, or ``never``."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "never"
    return str(int(value))


def _text(value: object) -> str:
    return str(value)


def fmt_count(value: object) -> str:
    """A whole number; an em dash for a missing one."""
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "—"
    return str(int(value))


TABLE1_COLUMNS: list[Column] = [
    ("suite", "Suite", _text),
    ("algorithm", "Algorithm", _text),
    ("network", "NN", _text),
    ("lr", "LR", fmt_lr),
    ("pearson_r", "PC", fmt_num),
    ("pc_ci_low", "PC CI low", fmt_num),
    ("pc_ci_high", "PC CI high", fmt_num),
    ("p_value", "p-value", fmt_p),
    ("paper_pc", "PC (paper)", fmt_num),
    ("paper_p_value", "p-value (paper)", fmt_p),
    ("paper_in_ci", "Paper's PC in CI", lambda v: str(v) if isinstance(v, str) and v else "—"),
    ("trials", "Trials", _text),
    ("episodes", "Episodes", _text),
    ("basis", "Basis", _text),
]
"""Table 1 of the paper (algorithm, network, learning rate, Pearson r, p-value), with avlib's bootstrap CI on PC, the
paper's own PC and p-value beside avlib's and whether the paper's PC lies inside that CI, plus suite, budget (trials x
episodes analysed) and basis (how incomplete runs were treated, :func:`avlib.analysis.basis.basis_text`). The network
of a substitute says what it stands in for."""


def fmt_ci(low: object, high: object, confidence: float, digits: int = 1) -> str:
    """A confidence interval in words: ``95% CI 12.0 to 15.5``."""
    return f"{confidence:.0%} CI {fmt_num(low, digits)} to {fmt_num(high, digits)}"


def fmt_budget(trials: object, episodes: object, basis: object) -> str:
    """What a configuration's numbers rest on: ``4 trials x 250 episodes, 4 complete``."""
    return f"{counted(trials, 'trial')} x {counted(episodes, 'episode')}, {basis}"


def fmt_converged(episode: object) -> str:
    """Where the rolling mean reached the bar for good: ``from episode 40``, or ``never``."""
    ep = fmt_episode(episode)
    return ep if ep == "never" else f"from episode {ep}"


def cells(df: pd.DataFrame, columns: Sequence[Column],
          titles: Mapping[str, str] | None = None) -> tuple[list[str], list[list[str]]]:
    """Header and formatted body of ``df`` for ``columns``; a ``suite`` column shows the suites' ``titles``."""
    if titles is not None and "suite" in df:
        df = df.assign(suite=df["suite"].map(lambda name: suite_title(str(name), titles)))
    header = [h for _, h, _ in columns]
    body = [[f(row[c]) for c, _, f in columns] for _, row in df.iterrows()]
    return header, body


def markdown(df: pd.DataFrame, columns: Sequence[Column], titles: Mapping[str, str] | None = None) -> str:
    """A GitHub-flavoured Markdown table (``titles``: see :func:`cells`)."""
    header, body = cells(df, columns, titles)
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"


_LATEX_ESCAPES = {"&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{", "}": r"\}",
                  "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "\\": r"\textbackslash{}", "—": "--"}


def latex_escape(text: str) -> str:
    """Escape LaTeX's special characters in plain text."""
    return "".join(_LATEX_ESCAPES.get(ch, ch) for ch in text)


def latex(df: pd.DataFrame, columns: Sequence[Column], caption: str, label: str, spec: str | None = None,
          titles: Mapping[str, str] | None = None) -> str:
    """A ``table`` environment with a booktabs ``tabular`` (needs ``\\usepackage{booktabs}``).

    ``spec`` aligns the columns (default: three left, the rest right); ``titles``: see :func:`cells`.
    """
    header, body = cells(df, columns, titles)
    spec = spec or "l" * 3 + "r" * (len(header) - 3)
    lines = [r"\begin{table}[t]", r"\centering", rf"\caption{{{latex_escape(caption)}}}", rf"\label{{{label}}}",
             rf"\begin{{tabular}}{{{spec}}}", r"\toprule", " & ".join(latex_escape(h) for h in header) + r" \\", r"\midrule"]
    lines += [" & ".join(latex_escape(c) for c in row) + r" \\" for row in body]
    lines += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(lines) + "\n"


TABLE1_CAPTION = ("Algorithms, networks and learning rates of the benchmark, with the Pearson correlation (PC) "
                  "between episode number and the evaluation reward averaged over the trials, its percentile "
                  "bootstrap CI over trials and its p-value, beside the paper's PC and p-value.")


def table1_latex(df: pd.DataFrame, titles: Mapping[str, str] | None = None) -> str:
    """Table 1 as LaTeX."""
    spec = "l" * 3 + "r" * (len(TABLE1_COLUMNS) - 4) + "l"  # the basis is text
    return latex(df, TABLE1_COLUMNS, TABLE1_CAPTION, "tab:pearson", spec, titles)


def _cfg(v: object) -> str:
    return str(v)


IQM_COLUMNS: list[Column] = [
    ("suite", "Suite", _text), ("config", "Configuration", _cfg), ("kind", "Kind", _text),
    ("iqm", "IQM", lambda v: fmt_num(v, 1)), ("ci_low", "CI low", lambda v: fmt_num(v, 1)),
    ("ci_high", "CI high", lambda v: fmt_num(v, 1)), ("mean", "Mean", lambda v: fmt_num(v, 1)),
    ("runs", "Runs (baseline: episodes)", _text), ("k", "Last K", fmt_count),
]
"""Final performance; baseline rows (kind ``baseline``) score evaluation episodes instead of runs."""
IMPROVEMENT_COLUMNS: list[Column] = [
    ("suite", "Suite", _text), ("x", "X", _cfg), ("y", "Y", _cfg),
    ("p_improvement", "P(X > Y)", fmt_num), ("ci_low", "CI low", fmt_num), ("ci_high", "CI high", fmt_num),
]
TREND_COLUMNS: list[Column] = [
    ("suite", "Suite", _text), ("config", "Configuration", _cfg),
    ("pearson_r", "Pearson r", fmt_num), ("pearson_p", "p", fmt_p), ("pearson_p_neff", "p (n_eff)", fmt_p),
    ("n_eff", "n_eff", lambda v: fmt_num(v, 1)), ("spearman_rho", "Spearman rho", fmt_num), ("spearman_p", "p", fmt_p),
    ("mk_tau", "Kendall tau", fmt_num), ("mk_p_hamed_rao", "p (Hamed-Rao)", fmt_p),
    ("sen_slope", "Sen slope", lambda v: fmt_num(v, 4)),
]
CLAIMS_COLUMNS: list[Column] = [
    ("claim", "Claim", _text), ("part", "Part", _text), ("statistic", "Statistic", _text), ("value", "Value", fmt_num),
    ("ci_low", "CI low", fmt_num), ("ci_high", "CI high", fmt_num), ("reference", "Reference", lambda v: fmt_num(v, 1)),
    ("verdict", "Verdict", _text), ("x_trials", "Trials X", fmt_count), ("x_episodes", "Episodes X", fmt_count),
    ("y_trials", "Trials Y", fmt_count), ("y_episodes", "Episodes Y", fmt_count), ("claim_verdict", "Claim verdict", _text),
]
"""The paper's claims, one row per part (:func:`avlib.analysis.claims.claims_table`); Y is empty for a bar."""
CONVERGENCE_COLUMNS: list[Column] = [
    ("suite", "Suite", _text), ("config", "Configuration", _cfg),
    ("episode", "Converged at episode", fmt_episode), ("runs_converged", "Runs converged", _text), ("runs", "Runs", _text),
    ("final_rolling", "Final rolling mean", lambda v: fmt_num(v, 1)),
]


def share_columns(df: pd.DataFrame) -> list[Column]:
    """One column per ``share_<cause>`` of ``df``, headed ``<cause> share``."""
    return [(c, c.removeprefix("share_").replace("_", " ") + " share", fmt_num) for c in df.columns if c.startswith("share_")]


def driving_columns(df: pd.DataFrame) -> list[Column]:
    """Columns of the driving table; one share column per terminal cause present."""
    cols: list[Column] = [("suite", "Suite", _text), ("config", "Configuration", _cfg),
                          ("completion_mean", "Completion", fmt_num), ("completion_final", "Completion (last K)", fmt_num)]
    success = [("success_steps", "Steps to success", lambda v: fmt_num(v, 0))] \
        if "success_steps" in df and df["success_steps"].notna().any() else []
    return cols + share_columns(df) + [("collisions_per_km", "Collisions/km", fmt_num)] + success


def baselines_columns(df: pd.DataFrame) -> list[Column]:
    """Columns of the baselines table; one share column per terminal cause present."""
    cols: list[Column] = [("suite", "Suite", _cfg), ("baseline", "Baseline", _text), ("reward", "Reward", _text),
                          ("episodes", "Episodes", _text), ("return_mean", "Mean return", lambda v: fmt_num(v, 1)),
                          ("ci_low", "CI low", lambda v: fmt_num(v, 1)), ("ci_high", "CI high", lambda v: fmt_num(v, 1)),
                          ("steps_mean", "Mean steps", lambda v: fmt_num(v, 0)), ("completion_mean", "Completion", fmt_num)]
    return cols + share_columns(df)
