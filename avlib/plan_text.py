"""The plan of ``avlib reproduce`` as console lines: what this machine is, each stage with its estimate, the total
(counting the stages without a measurement as such), what to run instead on a small machine, and at the end
what was left untrained with the command that trains it."""

from __future__ import annotations

from avlib.plan import DAY_S, Plan, TrainingStage, known_seconds
from avlib.train.loop import format_duration

CPU_WARNING_HOURS = 2.0
"""Above this many hours of planned training on a machine without CUDA, the plan says how to pick ``quick``."""
INSTEAD = ("every table and figure on a small budget: make reproduce PROFILE=quick (minutes; in "
           "build/profile-quick); paper/ from the committed runs: make paper")
"""What to run on a machine too small for the paper profile."""
CONFIRM = "make reproduce YES=1 (avlib reproduce --yes)"
"""The command that trains the stages :func:`avlib.plan.needs_confirmation` holds back."""


def machine(plan: Plan) -> str:
    """This machine as the plan sees it: cores and GPU."""
    return f"{plan.cores} cores, " + (f"GPU {plan.gpu}" if plan.gpu else "no GPU")


def amount(stages: list[TrainingStage], jobs: int) -> str:
    """The training time of ``stages``: one core's total and the wall time on ``jobs`` parallel jobs, with the
    stages that have no measurement counted as such (the known part is then a lower bound)."""
    seconds, unknown = known_seconds(stages)
    wall = max([seconds / jobs] + [s.seconds for s in stages if s.seconds is not None])
    if not unknown:
        return f"~{format_duration(seconds)} of one core, ~{format_duration(wall)} on {jobs} parallel jobs"
    if unknown == len(stages):
        return f"{unknown} stages without a measurement"
    return (f"≥ {format_duration(seconds)} of one core + {unknown} stages without a measurement "
            f"(≥ {format_duration(wall)} on {jobs} parallel jobs)")


def _stage_line(s: TrainingStage, note: str = "") -> str:
    eta = format_duration(s.seconds) if s.seconds is not None else "?"
    return (f"  {s.name:<30} {s.suite}/{s.config} {s.out.name}: {s.episodes_left} episodes, ~{eta} "
            f"({s.estimate.source}); {s.reason}{note}")


def describe(plan: Plan, rest: bool = True) -> list[str]:
    """The plan as console lines: this machine, one line per training stage, then the totals (and, on a CPU, what
    to run instead); ``rest``: the baselines, analysis and paper stages follow the training."""
    waiting = f" ({plan.after_traces} of them once trace_prep records the traces)" if plan.after_traces else ""
    kept = f", {len(plan.kept)} committed runs kept" if plan.kept else ""
    held = f", {len(plan.held)} only with --yes" if plan.held else ""
    busy = f", {len(plan.busy)} being trained by another process" if plan.busy else ""
    lines = [f"profile {plan.profile}: {len(plan.training)} training stages to run{held}, {plan.up_to_date} up to "
             f"date{waiting}{kept}{busy}; this machine: {machine(plan)}; {plan.jobs} at once on {plan.device}"]
    lines += [_stage_line(s) for s in plan.training]
    lines += [_stage_line(s, "; " + ("no measurement" if s.seconds is None else "longer than a day here")
                          + ": trains only with --yes") for s in plan.held]
    lines += [f"  {s.name:<30} {s.suite}/{s.config} {s.out.name}: {s.reason}" for s in plan.kept + plan.busy]
    every = plan.training + plan.held
    if every:
        then = "; then baselines, analysis and paper" if rest else ""
        lines.append(f"training: {amount(every, plan.jobs)}{then}")
        seconds, unknown = known_seconds(every)
        if plan.device == "cpu" and (unknown or seconds / plan.jobs > CPU_WARNING_HOURS * 3600) \
                and plan.profile == "paper":
            lines.append(f"no GPU here: the paper profile is a GPU job. Instead, {INSTEAD}")
    if plan.held:
        others = f" ({amount(plan.training, plan.jobs)})" if plan.training else ""
        paper = " and builds paper/ from the runs there are" if rest else ""
        lines.append(f"{len(plan.held)} stages take longer than a day here ({format_duration(DAY_S)} of one core) or "
                     f"have no measurement: they train only with {CONFIRM}; without it this run trains the other "
                     f"{len(plan.training)}{others}{paper}")
    return lines


def left_untrained(plan: Plan) -> list[str]:
    """The closing lines: the stages the plan left untrained (kept committed runs, stages another process is
    training, stages held for ``--yes``)
    and the command that trains each group."""
    lines = []
    if plan.kept:
        names = " ".join(s.name for s in plan.kept)
        lines += [f"{len(plan.kept)} committed runs kept as they are (out of date, no checkpoint here): {names}",
                  f"  train them again from the start: avlib reproduce --restart {names}  "
                  f"(make reproduce RESTART='{names}')"]
    if plan.busy:
        lines += [f"{len(plan.busy)} stages left to the process training them: {' '.join(s.name for s in plan.busy)}",
                  "  paper/ is not rebuilt while they train: once that process ends, run the same command again"]
    if plan.held:
        lines += [f"{len(plan.held)} stages left untrained ({amount(plan.held, plan.jobs)}): "
                  f"{' '.join(s.name for s in plan.held)}", f"  train them: {CONFIRM}"]
    return lines
