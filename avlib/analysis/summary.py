"""Per-configuration summaries of the tidy run table: curves, Table 1, final scores, trends, driving.

Every function takes the table of :func:`avlib.analysis.load.load_runs` (or one derived here) and
returns a DataFrame with one row per ``(suite, config)`` in the paper's order, so the tables, the
metrics file and the paper README all read from the same numbers.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from avlib.analysis import stats, trend
from avlib.analysis.config import AnalysisConfig
from avlib.analysis.published import paper_table1, same_paper_row
from avlib.names import algorithm_title, network_label

CONFIG_ORDER = ("reinforce-cnn", "a2c-cnn", "a2c-vit", "ppo-cnn", "ppo-vit", "a2c-resnet50")
"""Paper order (Table 1 rows, then Figure 3); a configuration of the same algorithm and paper network (``a2c-cnn_authors``)
takes its row's place, right after the row's own name; other configurations follow alphabetically."""
SUITE_ORDER = ("vista", "vista_text", "racecar", "vista_well_posed")
COLLISION_CAUSES = ("crash", "collision")
SUCCESS_CAUSES = ("passed",)
"""Terminal causes that end an episode in success (the overtaking task's completed pass)."""
KEYS = ["suite", "config"]
TRAINED = "trained"
"""``kind`` of a final-performance row of trained runs (baselines are ``baseline``)."""


def rank(values: pd.Series, order: tuple[str, ...]) -> pd.Series:
    """Sort keys of ``values``: their position in ``order``, then alphabetical for names not in it."""
    pos = {name: i for i, name in enumerate(order)}
    return values.map(lambda v: (pos.get(v, len(order)), v))


def config_rank(config: str) -> tuple[int, int, str]:
    """Sort key of a configuration: its paper row's place in :data:`CONFIG_ORDER` (by name, else by algorithm and
    paper network), the row's own name first, then the name."""
    if config in CONFIG_ORDER:
        return CONFIG_ORDER.index(config), 0, config
    row = next((i for i, name in enumerate(CONFIG_ORDER) if same_paper_row(name, config)), len(CONFIG_ORDER))
    return row, 1, config


def ordered(df: pd.DataFrame) -> pd.DataFrame:
    """Rows sorted by suite then configuration in the paper's order."""
    return df.sort_values(KEYS, key=lambda s: rank(s, SUITE_ORDER) if s.name == "suite" else s.map(config_rank),
                          kind="stable").reset_index(drop=True)


def curves(runs: pd.DataFrame, window: int) -> pd.DataFrame:
    """Trial statistics of the eval return per ``(suite, config, episode)`` and the rolling mean of the mean.

    Columns: ``mean, std, min, max, n_seeds, rolling``; ``std`` is 0 for a single trial.
    """
    g = runs.groupby([*KEYS, "episode"], sort=False)["eval_return"]
    out = g.agg(mean="mean", std="std", min="min", max="max", n_seeds="count").reset_index()
    out["std"] = out["std"].fillna(0.0)
    out = ordered(out.sort_values([*KEYS, "episode"], kind="stable"))  # stable: episodes stay in order
    out["rolling"] = np.concatenate([trend.rolling_mean(c["mean"].to_numpy(), window)
                                     for _, c in out.groupby(KEYS, sort=False)])
    return out


def _groups(df: pd.DataFrame):
    return df.groupby(KEYS, sort=False)


INSIDE, OUTSIDE = "inside", "outside"
"""Where the paper's PC lies relative to avlib's bootstrap CI on PC (Table 1's ``paper_in_ci``; empty: no paper
value, or no CI)."""


def paper_in_ci(paper_pc: float, low: float, high: float) -> str:
    """:data:`INSIDE` when ``low <= paper_pc <= high``, :data:`OUTSIDE` when not, ``""`` when any is NaN."""
    if any(np.isnan(v) for v in (paper_pc, low, high)):
        return ""
    return INSIDE if low <= paper_pc <= high else OUTSIDE


def trial_curves(runs: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """One configuration's analysed episodes as ``(trials, rows)`` eval returns, and the rows' episode numbers;
    the rows every trial has (all of them after :func:`avlib.analysis.basis.analysed_runs`)."""
    wide = runs.pivot_table(index="seed", columns="episode", values="eval_return", aggfunc="mean").dropna(axis=1)
    return wide.to_numpy(float), wide.columns.to_numpy(float)


def table1(runs: pd.DataFrame, curve: pd.DataFrame, basis: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """The paper's Table 1: Pearson r between episode and trial-averaged eval reward, its p-value, and its
    percentile bootstrap CI over trials (:func:`avlib.analysis.stats.pearson_trend_ci`).

    ``runs`` and ``curve`` are the analysed episodes (:func:`avlib.analysis.basis.analysed_runs`); each row
    also says how many trials and episodes it rests on and, from ``basis``, how incomplete runs were treated.
    ``paper_pc`` and ``paper_p_value`` are the paper's own numbers for the row
    (:data:`avlib.analysis.published.PAPER_TABLE1`; NaN where the paper gives none) and ``paper_in_ci`` whether
    the paper's PC lies inside the CI. ``substitute_for`` names the network a substitute stands in for
    (``cfg.substitutes``; empty otherwise), and ``network`` says so; ``incomplete`` counts the incomplete runs
    analysed.
    """
    bases = basis.set_index(KEYS)
    rows = []
    for (suite, config), c in _groups(curve):
        r = runs[(runs.suite == suite) & (runs.config == config)]
        pc, p = stats.pearson_trend(c["mean"].to_numpy(), c["episode"].to_numpy())
        ci = stats.pearson_trend_ci(*trial_curves(r), reps=cfg.bootstrap_reps, confidence=cfg.confidence,
                                    seed=cfg.bootstrap_seed)
        lrs = r["lr"].dropna().unique()
        algo, model = r.algo.iloc[0], r.model.iloc[0]
        paper_pc, paper_p = paper_table1(suite, algo, model)
        substitute = cfg.substitute_of(suite, config)
        rows.append({"suite": suite, "config": config, "algorithm": algorithm_title(algo),
                     "network": network_label(model, substitute), "lr": lrs[0] if len(lrs) == 1 else np.nan,
                     "pearson_r": pc, "p_value": p, "pc_ci_low": ci.low, "pc_ci_high": ci.high,
                     "paper_pc": paper_pc, "paper_p_value": paper_p, "paper_in_ci": paper_in_ci(paper_pc, ci.low, ci.high),
                     "trials": r.seed.nunique(), "episodes": len(c), "basis": bases.loc[(suite, config), "basis"],
                     "incomplete": int(bases.loc[(suite, config), "incomplete"]), "substitute_for": substitute or ""})
    return pd.DataFrame(rows)


def final_scores(runs: pd.DataFrame, last_k: int) -> pd.DataFrame:
    """Final performance per run: mean eval return over its last K episodes.

    K is ``min(last_k, length of the configuration's shortest run)`` so that all runs of a configuration
    are scored over the same window even when the runs are short (smoke/quick profiles).
    """
    rows = []
    for (suite, config), r in _groups(runs):
        k = int(min(last_k, r.groupby("seed").size().min()))
        for (seed, env_id), s in r.groupby(["seed", "env_id"], sort=True):
            rows.append({"suite": suite, "config": config, "env_id": env_id, "seed": seed, "k": k,
                         "final": float(s["eval_return"].iloc[-k:].mean())})
    return pd.DataFrame(rows)


def _per_task(f: pd.DataFrame) -> list[np.ndarray]:
    return [t["final"].to_numpy() for _, t in f.groupby("env_id", sort=True)]


def iqm_table(final: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """IQM of final performance per configuration with a stratified-bootstrap CI (tasks = ``env_id``)."""
    rows = []
    for (suite, config), f in _groups(final):
        ci = stats.stratified_bootstrap_ci(_per_task(f), reps=cfg.bootstrap_reps, confidence=cfg.confidence,
                                           seed=cfg.bootstrap_seed)
        rows.append({"suite": suite, "config": config, "kind": TRAINED, "iqm": ci.value, "ci_low": ci.low, "ci_high": ci.high,
                     "mean": float(f["final"].mean()), "runs": len(f), "tasks": f["env_id"].nunique(), "k": int(f.k.iloc[0])})
    return pd.DataFrame(rows)


def improvement_table(final: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """P(X > Y) for every pair of configurations evaluated on the same tasks, with bootstrap CIs."""
    rows = []
    for suite, s in final.groupby("suite", sort=False):
        configs = list(dict.fromkeys(ordered(s)["config"]))
        for x, y in itertools.combinations(configs, 2):
            fx, fy = s[s.config == x], s[s.config == y]
            if set(fx.env_id) != set(fy.env_id):
                continue  # different tasks: scores are not comparable
            ci = stats.probability_of_improvement(_per_task(fx), _per_task(fy), reps=cfg.bootstrap_reps,
                                                  confidence=cfg.confidence, seed=cfg.bootstrap_seed)
            rows.append({"suite": suite, "x": x, "y": y, "p_improvement": ci.value, "ci_low": ci.low, "ci_high": ci.high})
    return pd.DataFrame(rows, columns=["suite", "x", "y", "p_improvement", "ci_low", "ci_high"])


def trend_table(curve: pd.DataFrame) -> pd.DataFrame:
    """Trend of the trial-averaged curve: Pearson (naive and effective-n), Spearman, Mann-Kendall (Hamed-Rao)."""
    rows = []
    for (suite, config), c in _groups(curve):
        y, x = c["mean"].to_numpy(), c["episode"].to_numpy()
        r, p = stats.pearson_trend(y, x)
        _, p_eff, n_eff = trend.pearson_effective_n(y, x)
        rho, p_rho = stats.spearman_trend(y, x)
        mk = trend.mann_kendall(y)
        rows.append({"suite": suite, "config": config, "pearson_r": r, "pearson_p": p,
                     "pearson_p_neff": p_eff, "n_eff": n_eff, "spearman_rho": rho, "spearman_p": p_rho,
                     "mk_tau": mk.tau, "mk_p": mk.p_naive, "mk_p_hamed_rao": mk.p, "mk_correction": mk.correction,
                     "sen_slope": mk.sen_slope})
    return pd.DataFrame(rows)


def convergence_table(runs: pd.DataFrame, curve: pd.DataFrame, cfg: AnalysisConfig) -> pd.DataFrame:
    """First episode from which the rolling mean stays >= the suite's bar: of the trial mean, and per run."""
    rows = []
    for (suite, config), c in _groups(curve):
        bar = cfg.bar(suite)
        ep = trend.convergence_episode(c["mean"].to_numpy(), c["episode"].to_numpy(), bar, cfg.rolling_window)
        r = runs[(runs.suite == suite) & (runs.config == config)]
        per_run = [trend.convergence_episode(s["eval_return"].to_numpy(), s["episode"].to_numpy(), bar,
                                             cfg.rolling_window) for _, s in r.groupby("seed")]
        rows.append({"suite": suite, "config": config, "episode": ep, "runs_converged": sum(e is not None for e in per_run),
                     "runs": len(per_run), "final_rolling": float(c["rolling"].iloc[-1]), "bar": bar})
    out = pd.DataFrame(rows)
    out["episode"] = out["episode"].astype("Int64")  # "never" stays missing instead of turning the column to float
    return out


def terminal_causes(terminal: pd.Series) -> pd.Series:
    """One cause per evaluation episode: the trainer joins the causes of several eval episodes with ``|``."""
    from avlib.analysis.load import TIME_LIMIT

    causes = terminal.astype(str).str.split("|").explode().str.strip()
    return causes.replace("", TIME_LIMIT)


def cause_shares(causes: pd.Series, all_causes: list[str]) -> dict[str, float]:
    """``share_<cause>``: the fraction of ``causes`` that is each of ``all_causes`` (0 for an absent one)."""
    share = causes.value_counts(normalize=True)
    return {f"share_{c}": float(share.get(c, 0.0)) for c in all_causes}


def driving_table(runs: pd.DataFrame, final: pd.DataFrame) -> pd.DataFrame:
    """Track completion, terminal-cause shares, collisions per km and (where episodes can succeed, as a pass
    does) the mean steps of the successful evaluation episodes."""
    all_causes = sorted(terminal_causes(runs["eval_terminal"]).unique())
    rows = []
    for (suite, config), r in _groups(runs):
        k = int(final[(final.suite == suite) & (final.config == config)].k.iloc[0])
        tail = r.groupby("seed", group_keys=False).tail(k)
        causes = terminal_causes(r["eval_terminal"])
        row = {"suite": suite, "config": config, "completion_mean": float(r.eval_completion.mean()),
               "completion_final": float(tail.eval_completion.mean()), "eval_episodes": len(causes)}
        row |= cause_shares(causes, all_causes)
        km = r["eval_distance_m"].sum() / 1000.0 if "eval_distance_m" in r and r["eval_distance_m"].notna().any() else np.nan
        crashes = int(causes.isin(COLLISION_CAUSES).sum())
        row |= {"km": km, "collisions": crashes, "collisions_per_km": crashes / km if km and km > 0 else np.nan}
        won = r["eval_terminal"].astype(str).isin(SUCCESS_CAUSES)
        row["success_steps"] = float(r.loc[won, "eval_steps"].mean()) if won.any() else np.nan
        rows.append(row)
    return pd.DataFrame(rows)
