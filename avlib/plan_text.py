"""The plan of ``avlib reproduce`` as console lines."""

from __future__ import annotations

from avlib.plan import Plan
from avlib.train.loop import format_duration

CPU_WARNING_HOURS = 2.0
"""Above this many hours of planned training on a machine without CUDA, the plan says how to pick ``quick``."""


def describe(plan: Plan, rest: bool = True) -> list[str]:
    """The plan as console lines: one per training stage, then the totals (and, on a CPU, how to go smaller);
    ``rest``: the baselines, analysis and paper stages follow the training."""
    kept = f", {len(plan.kept)} committed runs kept" if plan.kept else ""
    lines = [f"profile {plan.profile}: {len(plan.training)} training stages to run, {plan.up_to_date} up to date{kept}; "
             f"{plan.jobs} at once on {plan.device}"]
    for s in plan.training:
        eta = format_duration(s.seconds) if s.seconds is not None else "?"
        lines.append(f"  {s.name:<30} {s.suite}/{s.config} {s.out.name}: {s.episodes_left} episodes, ~{eta} "
                     f"({s.estimate.source}); {s.reason}")
    for s in plan.kept:
        lines.append(f"  {s.name:<30} {s.suite}/{s.config} {s.out.name}: {s.reason}")
    total = plan.training_seconds()
    if plan.training and total is not None:
        wall = max(total / plan.jobs, max(s.seconds or 0.0 for s in plan.training))
        lines.append(f"training: ~{format_duration(total)} of one core, ~{format_duration(wall)} on {plan.jobs} "
                     f"parallel jobs" + ("; then baselines, analysis and paper" if rest else ""))
        if plan.device == "cpu" and wall > CPU_WARNING_HOURS * 3600 and plan.profile == "paper":
            lines.append(f"no GPU here: the paper profile will take ~{format_duration(wall)}. Every table and figure "
                         f"on a small budget: make reproduce PROFILE=quick (minutes; runs in build/profile-quick)")
    return lines


def left_untrained(plan: Plan) -> list[str]:
    """The closing lines: the committed runs the plan kept, and the command that trains them again."""
    if not plan.kept:
        return []
    names = " ".join(s.name for s in plan.kept)
    return [f"{len(plan.kept)} committed runs kept as they are (out of date, no checkpoint here): {names}",
            f"  train them again from the start: avlib reproduce --restart {names}  (make reproduce RESTART='{names}')"]
