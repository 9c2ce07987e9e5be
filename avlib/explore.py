"""Pictures for ``notebooks/explore.ipynb``: a trace, synthesized views at chosen offsets, the obstacle, the
Racecar track, and a rollout of a trained policy — what a researcher looks at first.

Each function returns images (uint8 RGB arrays) or a matplotlib figure, so the notebook holds no logic.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def trace_strip(trace_dir: str | Path, n: int = 5) -> list[tuple[str, np.ndarray]]:
    """``n`` recorded frames spread over the trace, labelled with their time."""
    from avlib.envs.vista.trace import Trace

    trace = Trace.load(trace_dir)
    frames = trace.frames()
    picks = np.linspace(0, len(frames) - 1, n).round().astype(int)
    return [(f"t={trace.frame_times[i] - trace.frame_times[0]:.1f} s", np.asarray(frames[i])) for i in picks]


def offset_views(trace_dir: str | Path, frame: int, offsets: list[tuple[float, float]],
                 with_truth: bool = True) -> list[tuple[str, np.ndarray]]:
    """Full synthesized frames at ``(lateral m, yaw degrees)`` offsets from the recorded pose of ``frame``.

    With ``with_truth`` (traces recorded by avlib, which store their 3-D world), each view is followed by the
    true view rendered from the world at the same pose — the error of data-driven synthesis made visible.
    """
    from avlib.bench.fidelity import psnr
    from avlib.envs.vista.dynamics import compose
    from avlib.envs.vista.routes import SIM_SIZE
    from avlib.envs.vista.synthesis import CameraModel, full_region, synthesize
    from avlib.envs.vista.trace import Trace
    from avlib.envs.vista.world import RoadWorld

    trace = Trace.load(trace_dir)
    camera = trace.camera.resized(*SIM_SIZE)
    model = CameraModel(camera, trace.camera)
    source = np.asarray(trace.frames()[frame])
    world = RoadWorld.load(trace_dir) if with_truth and (Path(trace_dir) / "avlib_world.json").is_file() else None
    views = []
    for lateral, yaw_deg in offsets:
        rel = (lateral, 0.0, math.radians(yaw_deg))
        synth = synthesize(model, source, rel, full_region(camera))
        if world is None:
            views.append((f"synthesized {lateral:+.1f} m {yaw_deg:+.0f} deg", synth))
            continue
        true = world.render_view(np.array(compose(tuple(world.human_poses[frame]), *rel)), camera, size=SIM_SIZE)
        views.append((f"synthesized {lateral:+.1f} m {yaw_deg:+.0f} deg ({psnr(synth, true):.1f} dB)", synth))
        views.append(("true view", true))
    return views


def obstacle_views(trace_dir: str | Path, seed: int = 0, steps: tuple[int, ...] = (0, 60, 120, 150)
                   ) -> list[tuple[str, np.ndarray]]:
    """Rendered frames of ``avlib/VistaLaneObstacle-v0`` driving straight at the obstacle, and the 70x310 input."""
    import gymnasium

    import avlib  # noqa: F401

    env = gymnasium.make("avlib/VistaLaneObstacle-v0", trace_paths=[str(trace_dir)], render_mode="rgb_array")
    obs, info = env.reset(seed=seed)
    views, step, terminated, truncated = [], 0, False, False
    try:
        for target in steps:
            while step < target and not (terminated or truncated):
                obs, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
                step += 1
            views.append((f"step {step}: obstacle {info.get('obstacle_distance_m', float('nan')):.0f} m ahead", env.render()))
            if terminated or truncated:
                break
        views.append(("observation (70x310)", obs))
    finally:
        env.close()
    return views


def racecar_views(track: str = "austria", seed: int = 0, image_size: int = 128) -> list[tuple[str, np.ndarray]]:
    """The Racecar chase-camera frame and the on-board camera image at the start of an episode."""
    import gymnasium

    import avlib  # noqa: F401

    env = gymnasium.make("avlib/RacecarLane-v0", track=track, image_size=image_size, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    views = [(f"{track}: chase camera", env.render()), (f"on-board camera ({image_size}x{image_size})", obs)]
    env.close()
    return views


def policy_rollout(run_dir: str | Path, seed: int = 0, n: int = 6) -> list[tuple[str, np.ndarray]]:
    """``n`` frames of one evaluation episode of a run's final policy, with its return and terminal cause."""
    from avlib.rollout import rollout

    episode = rollout(run_dir, seed=seed, frame_every=1)
    picks = np.linspace(0, len(episode.frames) - 1, n).round().astype(int)
    title = f"return {episode.total_reward:.1f}, {episode.steps} steps, ends: {episode.terminal}"
    return [(f"{title} | step {i}" if k == 0 else f"step {i}", episode.frames[i]) for k, i in enumerate(picks)]


def show(views: list[tuple[str, np.ndarray]], columns: int = 3, width: float = 15.0):
    """A grid of labelled images; returns the matplotlib figure."""
    import matplotlib.pyplot as plt

    rows = math.ceil(len(views) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(width, width / columns * 0.7 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (label, image) in zip(axes.flat, views, strict=False):
        ax.imshow(image)
        ax.set_title(label, fontsize=9)
    fig.tight_layout()
    return fig
