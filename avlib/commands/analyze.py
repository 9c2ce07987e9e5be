"""``avlib analyze RUNS --out DIR``: Table 1, the statistics beyond it, metrics, plots data and figures."""

from __future__ import annotations

import argparse

from avlib import config
from avlib.analysis.config import from_params
from avlib.names import config_label
from avlib.wording import counted


def register(parser: argparse.ArgumentParser) -> None:
    """Add the arguments of ``avlib analyze`` to ``parser``."""
    parser.add_argument("runs", help="runs folder: <suite>/<algo>-<model>/seed<k>/episodes.csv below it (e.g. data/runs)")
    parser.add_argument("--out", required=True, help="output folder for tables, metrics.json, curves.csv and figures/")
    parser.add_argument("--params", default=None,
                        help="params file (default: params.yaml): the suites' bars and titles, learning rates for runs "
                             "without one, and the analysis section")
    parser.add_argument("--last-k", type=int, default=None, help="final performance over the last K episodes (default 20)")
    parser.add_argument("--window", type=int, default=None, help="rolling-mean window (default: params or 20)")
    parser.add_argument("--bar", type=_suite_bar, action="append", default=None, metavar="SUITE=BAR",
                        help="convergence bar of one suite, e.g. racecar=39.4 (repeatable; default: the params file's)")
    parser.add_argument("--incomplete", choices=("common", "exclude"), default=None,
                        help="incomplete runs: analyse all runs on their common episodes, or exclude them "
                             "(default: params or common)")
    parser.add_argument("--baselines", default=None, metavar="DIR",
                        help="folder of <suite>.csv baseline episodes (e.g. data/baselines); default: none")
    parser.add_argument("--reps", type=int, default=None, help="bootstrap resamples (default 5000)")
    parser.add_argument("--seed", type=int, default=None, help="bootstrap seed (default 0)")
    parser.add_argument("--spread", choices=("minmax", "std"), default=None, help="band in the figures (default minmax)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures (tables and metrics only)")
    parser.set_defaults(func=_run)


def _suite_bar(text: str) -> tuple[str, float]:
    """``SUITE=BAR`` as a pair."""
    suite, sep, value = text.partition("=")
    try:
        bar = float(value)
    except ValueError:
        bar = None
    if not sep or not suite or bar is None:
        raise argparse.ArgumentTypeError(f"{text!r}: expected SUITE=BAR, e.g. racecar=39.4")
    return suite, bar


def settings(args: argparse.Namespace):
    """The analysis settings and learning rates: flags override the params file (default ``params.yaml``: its suites'
    bars, titles and comparisons)."""
    return from_params(config.load(args.params), last_k=args.last_k, rolling_window=args.window,
                       convergence_bar=dict(args.bar or []), incomplete=args.incomplete, bootstrap_reps=args.reps,
                       bootstrap_seed=args.seed, spread=args.spread)


def _run(args: argparse.Namespace) -> int:
    from avlib.analysis.pipeline import analyze

    cfg, lrs = settings(args)
    result = analyze(args.runs, args.out, cfg, lrs=lrs, figures=not args.no_figures, baselines_dir=args.baselines)
    t1 = result.tables["table1"]
    print(f"analyzed {result.runs.groupby(['suite', 'config', 'seed']).ngroups} runs of {len(t1)} configurations "
          f"-> {args.out}")
    for _, row in t1.iterrows():
        print(f"  {row['suite']}/{config_label(row['config'], row['substitute_for'] or None)}: PC {row['pearson_r']:.3f} "
              f"(CI {row['pc_ci_low']:.3f} to {row['pc_ci_high']:.3f}, p {row['p_value']:.3g}), "
              f"{counted(row['trials'], 'trial')} x {counted(row['episodes'], 'episode')} ({row['basis']})")
    for note in result.notes:
        print(f"  note: {note}")
    return 0
