"""How long a training stage will take, before it runs: from committed runs of the same configuration, else from
the throughput measured in ``bench/train_speed.csv``.

A finished or partial run of the same (suite, configuration) gives the best figure: its ``run.json`` records the
wall time of the episodes it holds, evaluation included. Without one, the estimate multiplies an assumed number
of environment steps per episode (the suite's, :meth:`avlib.config.Params.assumed_steps`: its own or its task's,
:attr:`avlib.envs.tasks.Task.assumed_steps`) by the benchmark's steps/s for the algorithm, network,
precision and device. Both are rough: episodes lengthen as a policy learns to stay on the road.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from avlib import paths

STAGE_OVERHEAD_S = 10.0
"""Seconds a training stage spends outside its episodes: papermill starting a kernel, imports, building the
network, the evaluation video (8-12 s for a stage with nothing to train, on the 2-core development machine)."""


@dataclass(frozen=True)
class Estimate:
    """Seconds per episode of one configuration, and where the figure comes from."""

    seconds_per_episode: float | None
    source: str

    def seconds(self, episodes: int) -> float | None:
        """Seconds for a stage with ``episodes`` more episodes (``None`` when unknown)."""
        return None if self.seconds_per_episode is None else STAGE_OVERHEAD_S + self.seconds_per_episode * episodes


def from_runs(runs_dir: Path, suite: str, config: str) -> Estimate | None:
    """Mean wall time per episode over the recorded runs ``runs_dir/<suite>/<config>/trial*/run.json``."""
    spent, episodes = 0.0, 0
    for meta_path in sorted((runs_dir / suite / config).glob("trial*/run.json")):
        try:
            meta = json.loads(meta_path.read_text())
            wall, done = float(meta["timings"]["wall_s"]), int(meta["episodes_done"])
        except (OSError, ValueError, KeyError, TypeError):
            continue  # a damaged run.json is the analysis's to report; here it just gives no figure
        if wall > 0 and done > 0:
            spent, episodes = spent + wall, episodes + done
    if not episodes:
        return None
    return Estimate(spent / episodes, f"{episodes} recorded episodes")


def bench_rate(env_id: str, algo: str, model: str, precision: str, device: str,
               table: Path = paths.BENCH / "train_speed.csv") -> tuple[float, str] | None:
    """Steps/s of avlib's protocol schedule in ``bench/train_speed.csv`` (one thread) and the env it was measured
    on: ``env_id``'s row, else the same configuration on another env (the network's cost dominates); a row of
    another schedule where none has the protocol's (an off-policy algorithm updates every step under either, and
    is measured with ``steps``); ``None``. Rows measured with ``--set`` values are skipped."""
    try:
        with table.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        return None
    wanted = (algo, model, "avlib", precision, device)
    same = [r for r in rows if (r.get("algo"), r.get("model"), r.get("impl"), r.get("precision"), r.get("device")) == wanted
            and not r.get("settings")]  # a row measured with --set values is not the stage's configuration
    for row in sorted(same, key=lambda r: (r.get("schedule") != "protocol", r.get("env") != env_id)):
        try:
            return float(row["steps_per_s"]), str(row.get("env"))
        except (KeyError, ValueError):
            continue
    return None


def fmt_rate(value: Any) -> str:
    """A rate (steps/s) with one decimal, or three significant digits below 1 (an off-policy step on a CPU takes
    seconds); ``""`` for a missing value."""
    try:
        rate = float(value)
    except (TypeError, ValueError):
        return ""
    return f"{rate:.1f}" if abs(rate) >= 1 else f"{rate:.3g}"


def estimate(runs_dir: Path, suite: str, env_id: str, algo: str, model: str, precision: str, device: str,
             max_episode_steps: int | None = None, assumed_steps: int = 200, own_settings: str | None = None) -> Estimate:
    """The best available figure for one configuration (see the module docstring); ``max_episode_steps`` is the
    profile's cap on episode length, which bounds ``assumed_steps`` (environment steps per protocol episode,
    training and evaluation together, used when no run has been recorded yet). ``own_settings`` names the blocks a
    suite overrides among ``algos``, ``models`` and ``protocol``: the benchmark measured the top-level settings, not
    the suite's, so until the suite has runs of its own the figure says it is only the top level's rate."""
    recorded = from_runs(runs_dir, suite, f"{algo}-{model}")
    if recorded:
        return recorded
    measured = bench_rate(env_id, algo, model, precision, device)
    if measured and measured[0] > 0:
        rate, where = measured
        steps = min(assumed_steps, 2 * max_episode_steps) if max_episode_steps else assumed_steps
        on = "" if where == env_id else f" on {where}"
        of = f" of the top-level settings, not the suite's own {own_settings}" if own_settings else ""
        return Estimate(steps / rate, f"bench/train_speed.csv {fmt_rate(rate)} steps/s{on}{of} x {steps} steps/episode")
    return Estimate(None, "no measurement")
