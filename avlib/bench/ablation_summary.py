"""The results of ``avlib bench ablation``: its run folders read back into one table, its Markdown and its figure.

``ablation.csv`` (:data:`COLUMNS`, one row per algorithm and setting), ``ablation.md`` (the table and the command that
made it) and ``ablation.png``/``.pdf`` (per algorithm, each setting's seed-mean curve as a trailing rolling mean over
:data:`ROLLING_ROWS` rows, the authors' window).
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
from pathlib import Path
from typing import Any

from avlib import io as avio
from avlib import paths
from avlib.bench.ablation_settings import (
    AUTHORS,
    AUTHORS_SUITE,
    NETWORK,
    PREVIOUS,
    PREVIOUS_SUITE,
    base_models,
    selected,
)
from avlib.bench.common import optional_flags, params_flags
from avlib.train.records import csv_text

ROLLING_ROWS = 10
"""The figure's rolling window, the authors' (their figures' 10-row trailing mean)."""
FIRST_ROWS, LAST_ROWS = 10, 20
COLUMNS = ("algo", "setting", "switched_back", "model", "seeds", "rows", "pearson_r", "pearson_p", "first10_mean",
           "last20_mean", "zero_return", "yardstick_return", "yardstick_crash_share", "yardstick_steps",
           "yardstick_zero_return", "s_per_row", "note")
"""``ablation.csv``: per algorithm and setting, the seeds and rows analysed; Pearson r (and p) of row index vs the seed
mean (:func:`avlib.analysis.stats.pearson_trend`); the seed mean's mean over the first 10 and the last 20 rows; the
zero action's mean return in the setting's environment; the yardstick (the final policies' mean-action return, crash
share and length in the authors' environment, and the zero action's return there); training seconds per row."""


def run_folder(out: Path, algo: str, setting: str, seed: int) -> Path:
    """Where one run of the ablation lives."""
    return Path(out) / algo / setting / f"seed{seed}"


def _read_rows(folder: Path, rows: int) -> list[float]:
    with open(folder / "episodes.csv", newline="") as fh:
        return [float(r["eval_return"]) for r in csv.DictReader(fh)][:rows]


def _mean(values: list[float]) -> float:
    return sum(values) / len(values) if values else float("nan")


def summarize(args: argparse.Namespace, models: dict[str, str]) -> list[dict[str, Any]]:
    """One row of :data:`COLUMNS` per algorithm and setting (a left-out setting: its note, no numbers), with the seed
    mean curve under ``curve`` for the figure."""
    from avlib.analysis.stats import pearson_trend  # scipy

    table = []
    for algo in dict.fromkeys(args.algo):
        for setting in selected(algo, models[algo], args.settings):
            row: dict[str, Any] = {"algo": algo, "setting": setting.name, "switched_back": setting.title,
                                   "model": setting.model, "note": setting.note, "curve": []}
            if not setting.note:
                seeds = list(dict.fromkeys(args.seeds))
                folders = [run_folder(args.out, algo, setting.name, s) for s in seeds]
                curves = [_read_rows(f, args.rows) for f in folders]
                length = min(len(c) for c in curves)
                curve = [_mean([c[i] for c in curves]) for i in range(length)]
                sticks = [json.loads((f / "yardstick.json").read_text()) for f in folders]
                walls = [json.loads((f / "run.json").read_text())["timings"]["wall_s"] for f in folders]
                episodes = [e for s in sticks for e in s["episodes"]]
                r, p = pearson_trend(curve)
                diverged = [f"seed {s} diverged after {len(c)} row{'s' * (len(c) != 1)}"
                            for s, c, y in zip(seeds, curves, sticks, strict=True) if "diverged" in y]
                row.update(note="; ".join(diverged), seeds=" ".join(map(str, seeds)), rows=length, pearson_r=r,
                           pearson_p=p,
                           first10_mean=_mean(curve[:FIRST_ROWS]), last20_mean=_mean(curve[-LAST_ROWS:]),
                           zero_return=_mean([e["return"] for s in sticks for e in s["zero_own"]]),
                           yardstick_return=_mean([e["return"] for e in episodes]),
                           yardstick_crash_share=_mean([float(e["terminal"] == "crash") for e in episodes]),
                           yardstick_steps=_mean([float(e["steps"]) for e in episodes]),
                           yardstick_zero_return=_mean([e["return"] for s in sticks for e in s["zero_authors"]]),
                           s_per_row=_mean([w / max(len(c), 1) for w, c in zip(walls, curves, strict=True)]),
                           curve=curve)
            table.append(row)
    return table


def command(args: argparse.Namespace) -> str:
    """The ``avlib bench ablation`` command line that makes ``args``' results."""
    parts = ["avlib", "bench", "ablation", "--algo", *dict.fromkeys(args.algo), "--seeds", *map(str, args.seeds),
             "--rows", str(args.rows)]
    parts += ["--settings", *args.settings] if args.settings else []
    parts += [part for item in args.base_model or [] for part in ("--base-model", item)]
    parts += ["--eval-episodes", str(args.eval_episodes)] if args.eval_episodes != 5 else []
    parts += [] if Path(args.out).resolve() == (paths.BENCH / "ablation").resolve() else ["--out", str(args.out)]
    parts += params_flags(args) + optional_flags((), args.trace)
    return shlex.join(parts)


def _cell(value: Any, digits: int = 1) -> str:
    if value is None or value == "" or value != value:
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def markdown(table: list[dict[str, Any]]) -> str:
    """The table as Markdown."""
    head = ["algo", "setting", "switched back", "network", "seeds", "rows", "Pearson r (p)", "first 10 rows",
            "last 20 rows", "zero action", "yardstick: return", "crash share", "steps", "s per row", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in table:
        if "pearson_r" not in r:  # left out
            cells = [r["algo"], r["setting"], r["switched_back"], r["model"]] + ["-"] * (len(head) - 5) + [r["note"]]
        else:
            cells = [r["algo"], r["setting"], r["switched_back"], r["model"], r["seeds"], str(r["rows"]),
                     f"{_cell(r['pearson_r'], 3)} ({_cell(r['pearson_p'], 3)})", _cell(r["first10_mean"]),
                     _cell(r["last20_mean"]), _cell(r["zero_return"]), _cell(r["yardstick_return"]),
                     _cell(r["yardstick_crash_share"], 2), _cell(r["yardstick_steps"], 0), _cell(r["s_per_row"]),
                     r["note"]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_results(args: argparse.Namespace, table: list[dict[str, Any]]) -> list[Path]:
    """``ablation.csv``, ``ablation.md`` and the figure (``ablation.png`` and ``.pdf``) in ``--out``."""
    out = Path(args.out)
    avio.write_text(out / "ablation.csv", csv_text(table, COLUMNS))
    zero = {r["algo"]: r["yardstick_zero_return"] for r in table if r["setting"] == AUTHORS and "pearson_r" in r}
    text = [
        "# One factor at a time: from the authors' protocol back to avlib's earlier reading", "",
        f"`{command(args)}`", "",
        f"Base (`{AUTHORS}`): the `{AUTHORS_SUITE}` suite's settings (the authors' scripts, params.yaml "
        f"`suites.{AUTHORS_SUITE}.overrides`). Each setting switches one factor back to the top-level value (the "
        f"`{PREVIOUS_SUITE}` suite's); `{PREVIOUS}` switches every factor back. The learning rate is the base "
        "configuration's in every setting. Base networks: "
        + ", ".join(f"{algo} `{model}`" for algo, model in base_models(args.base_model).items() if algo in args.algo)
        + f"; `{NETWORK}` trains the other of the authors' network and avlib's counterpart (left out where that is a "
        "GPU job). A row is what the setting's `protocol.rows` makes it (authors: PPO the "
        "training episode's return under sampled actions, A2C an update of 10 vector steps and its sampled test "
        "episode; evaluation: one mean-action evaluation episode per training episode), so rows differ in meaning "
        "and in reward scale between settings; the yardstick compares them on one scale: each final policy's "
        "mean-action return in the authors' environment, over "
        f"{args.eval_episodes} episodes per seed (the zero action scores "
        + (", ".join(f"{algo}: {_cell(v)}" for algo, v in zero.items()) or "-") + " there). Pearson r: row index "
        "vs the seed mean; zero action: its mean return in the setting's own environment on the yardstick's seeds.",
        "", markdown(table)]
    avio.write_text(out / "ablation.md", "\n".join(text))
    return [out / "ablation.csv", out / "ablation.md", *draw(table, out / "ablation")]


def draw(table: list[dict[str, Any]], stem: Path) -> list[Path]:
    """Per algorithm, the trailing rolling mean (:data:`ROLLING_ROWS` rows) of each setting's seed mean curve."""
    from matplotlib.figure import Figure

    from avlib.analysis.trend import rolling_mean  # scipy
    from avlib.plots import save_figure  # pandas

    algos = list(dict.fromkeys(r["algo"] for r in table))
    fig = Figure(figsize=(6.5 * len(algos), 4.5), layout="constrained")
    for ax, algo in zip(fig.subplots(1, len(algos), squeeze=False)[0], algos, strict=True):
        for r in (r for r in table if r["algo"] == algo and r["curve"]):
            style = {"color": "black", "linewidth": 2.4} if r["setting"] in (AUTHORS, PREVIOUS) else {"linewidth": 1.2}
            if r["setting"] == PREVIOUS:
                style["linestyle"] = "--"
            ax.plot(range(1, len(r["curve"]) + 1), rolling_mean(r["curve"], ROLLING_ROWS), label=r["setting"], **style)
        ax.set(title=f"{algo}: one factor switched back", xlabel="row", ylabel="row return (seed mean)")
        ax.legend(fontsize=7)
    fig.suptitle(f"{ROLLING_ROWS}-row rolling mean; rows and reward scale differ between settings (see ablation.md)",
                 fontsize=9)
    return save_figure(fig, stem)
