"""Pictures for ``notebooks/explore.ipynb``: a trace, synthesized views at chosen offsets, the obstacle, an
overtaking episode, the Racecar track, and a rollout of a trained policy — what a researcher looks at first.

Each function returns images (uint8 RGB arrays) or a matplotlib figure, so the notebook holds no logic. The
notebook needs no pipeline output: :func:`trace_folder` records a short stand-in when a trace is missing, and
:func:`policy_rollout` says in one line how to train the policy it would show.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

import avlib  # noqa: F401
from avlib import config, paths
from avlib.envs.vista.dynamics import compose
from avlib.envs.vista.pursuit import VistaOvertaker
from avlib.envs.vista.recorder import record_trace
from avlib.envs.vista.regions import full_region
from avlib.envs.vista.routes import SIM_SIZE
from avlib.envs.vista.synthesis import CameraModel, synthesize
from avlib.envs.vista.trace import Trace, TraceError
from avlib.envs.vista.world import RoadWorld
from avlib.envs.vista_real.metrics import psnr
from avlib.rollout import rollout

STAND_IN_DIR = paths.DATA / "explore"
"""Where :func:`trace_folder` records stand-in traces (not a pipeline output)."""
STAND_IN_SECONDS = 12.0
"""Length of the stand-in trace: enough for the obstacle task's starts (5 s of road ahead) and frame 120."""
STAND_IN_SIZE = (200, 320)
"""(h, w) of the stand-in trace's frames: small, so it records in seconds."""


def trace_folder(trace: str | Path) -> Path:
    """The trace folder ``trace`` (relative to :data:`avlib.paths.ROOT`), or a short stand-in when it holds none.

    The stand-in is a :data:`STAND_IN_SECONDS` s, :data:`STAND_IN_SIZE` recording of the same drive of
    ``params.yaml`` (the hard trace if ``trace`` names none of them), made once under :data:`STAND_IN_DIR`.
    """

    folder = paths.ROOT / trace
    if folder.is_dir():
        return folder
    traces = config.load().traces
    recordings = {r.name: r for r in traces.recordings}
    rec = recordings.get(folder.name, recordings[traces.hard_trace])
    out = STAND_IN_DIR / f"{rec.name}-{STAND_IN_SECONDS:g}s"
    try:
        Trace.load(out)
    except TraceError:
        record_trace(out, rec.road, rec.reverse, rec.lighting, STAND_IN_SECONDS, STAND_IN_SIZE, rec.seed)
    h, w = STAND_IN_SIZE
    print(f"no trace in {trace}: using a {STAND_IN_SECONDS:g} s {h}x{w} recording of {rec.name} in "
          f"{paths.portable(out)} (`dvc repro trace_prep` records the full traces)")
    return out


def trace_strip(trace_dir: str | Path, n: int = 5) -> list[tuple[str, np.ndarray]]:
    """``n`` recorded frames spread over the trace, labelled with their time."""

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


def obstacle_views(trace_dir: str | Path, seed: int = 0, n: int = 4, max_steps: int = 300
                   ) -> list[tuple[str, np.ndarray]]:
    """Rendered frames of ``avlib/VistaLaneObstacle-v0`` driving straight at the obstacle, and the 70x310 input.

    The ``n`` frames are spread over the steps the drive reaches: from the start to where the episode ends (a
    straight drive on a curved road leaves the lane) or ``max_steps``. The first label says how the drive ended.
    """
    import gymnasium

    env = gymnasium.make("avlib/VistaLaneObstacle-v0", trace_paths=[str(trace_dir)], render_mode="rgb_array")
    try:
        end, cause = _straight_drive(env, seed, max_steps)
        picks = set(np.linspace(0, end, n).round().astype(int).tolist())
        title = f"straight drive: {cause} at step {end}" if cause else f"straight drive: {end} steps"
        obs, info = env.reset(seed=seed)  # the same episode again, now rendering the picked steps
        views = []
        for step in range(end + 1):
            if step > 0:
                obs, _, _, _, info = env.step(np.zeros(1, np.float32))
            if step in picks:
                label = f"step {step}: obstacle {info.get('obstacle_distance_m', float('nan')):.0f} m ahead"
                views.append((f"{title} | {label}" if not views else label, env.render()))
        views.append((f"observation at step {end} (70x310)", obs))
    finally:
        env.close()
    return views


def _straight_drive(env, seed: int, max_steps: int) -> tuple[int, str | None]:
    """The last step of a zero-steering episode (at most ``max_steps``) and how it ended (None: still driving)."""
    env.reset(seed=seed)
    for step in range(1, max_steps + 1):
        _, _, terminated, truncated, info = env.step(np.zeros(1, np.float32))
        if terminated or truncated:
            return step, (info["terminal"] or "time limit").replace("_", " ")
    return max_steps, None


def overtaking(trace_dir: str | Path, seed: int = 0, n: int = 4, min_steps_ahead: int = 300):
    """The scripted overtaker's episode on ``avlib/VistaOvertake-v0``: ``n`` rendered frames spread over it, and a
    figure of the lead car's gap and the ego's lateral offset (lanes shaded) over time.

    ``min_steps_ahead`` (10 s) is below the task's 20 s so the 12 s stand-in trace has starts; the first label
    says how the episode ended.
    """
    import gymnasium
    import matplotlib.pyplot as plt

    env = gymnasium.make("avlib/VistaOvertake-v0", trace_paths=[str(trace_dir)], render_mode="rgb_array",
                         min_steps_ahead=min_steps_ahead)
    driver = VistaOvertaker()
    try:
        _, info = env.reset(seed=seed)
        driver.reset(env)
        frames, gaps, laterals = [env.render()], [info["lead_gap_m"]], [info["lateral_m"]]
        while True:
            _, _, terminated, truncated, info = env.step(driver(env))
            frames.append(env.render())
            gaps.append(info["lead_gap_m"])
            laterals.append(info["lateral_m"])
            if terminated or truncated:
                break
        lane_width = env.unwrapped.config.lane_width
    finally:
        env.close()
    end = (info["terminal"] or "time limit").replace("_", " ")
    picks = np.linspace(0, len(frames) - 1, n).round().astype(int)
    views = [(f"{'scripted overtaker: ' + end + ' at step ' + str(len(frames) - 1) + ' | ' if k == 0 else ''}"
              f"step {i}: lead {gaps[i]:+.0f} m", frames[i]) for k, i in enumerate(picks)]
    t = np.arange(len(gaps)) / 30.0
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 4.5), sharex=True)
    top.plot(t, gaps)
    top.axhline(0.0, color="grey", lw=0.8)
    top.set_ylabel("lead gap (m)")
    bottom.axhspan(-lane_width / 2, lane_width / 2, color="tab:green", alpha=0.15, label="own lane")
    bottom.axhspan(-1.5 * lane_width, -lane_width / 2, color="tab:blue", alpha=0.15, label="passing lane")
    bottom.plot(t, laterals, color="black")
    bottom.set_ylabel("lateral (m, + right)")
    bottom.set_xlabel("time (s)")
    bottom.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    plt.close(fig)
    return views, fig


def racecar_views(track: str = "austria", seed: int = 0, image_size: int = 128) -> list[tuple[str, np.ndarray]]:
    """The Racecar chase-camera frame and the on-board camera image at the start of an episode."""
    import gymnasium

    env = gymnasium.make("avlib/RacecarLane-v0", track=track, image_size=image_size, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    views = [(f"{track}: chase camera", env.render()), (f"on-board camera ({image_size}x{image_size})", obs)]
    env.close()
    return views


def policy_rollout(run_dir: str | Path, seed: int = 0, n: int = 6) -> list[tuple[str, np.ndarray]]:
    """``n`` frames of one evaluation episode of a run's final policy, with its return and terminal cause.

    The policy is the run's checkpoint when it is on this machine, else the ``policy.safetensors`` the run ships
    (:func:`avlib.rollout.policy_file`). With neither, prints one line saying how to train it and returns no frames.
    """

    try:
        episode = rollout(run_dir, seed=seed, frame_every=1)
    except FileNotFoundError:  # neither its checkpoint nor its policy.safetensors (avlib.rollout.policy_file)
        print(no_policy_line(run_dir))
        return []
    picks = np.linspace(0, len(episode.frames) - 1, n).round().astype(int)
    title = f"return {episode.total_reward:.1f}, {episode.steps} steps, ends: {episode.terminal}"
    return [(f"{title} | step {i}" if k == 0 else f"step {i}", episode.frames[i]) for k, i in enumerate(picks)]


def no_policy_line(run_dir: str | Path) -> str:
    """What to say of a run with no trained policy here, and the command that trains it."""

    where = paths.portable(run_dir)
    parts = Path(where).parts
    if len(parts) == 5 and parts[:2] == ("data", "runs"):  # a pipeline run: data/runs/<suite>/<config>/trial<k>
        run = "/".join(parts[2:])
        how = f"`make reproduce RESTART={run}` (avlib reproduce --restart {run}) trains it"
    else:
        how = f"`avlib train ... --out {where}` trains it"
    return (f"no trained policy for {where}: its checkpoint is not on this machine and the run holds no {paths.RUN_WEIGHTS} "
            f"(runs trained before it was written, and AC-ViT and ResNet50 runs, whose policy is too large to ship); {how}")


def show(views: list[tuple[str, np.ndarray]], columns: int = 3, width: float = 15.0):
    """A grid of labelled images; returns the matplotlib figure (None, drawing nothing, for no images)."""
    import matplotlib.pyplot as plt

    if not views:
        return None

    rows = math.ceil(len(views) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(width, width / columns * 0.7 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, (label, image) in zip(axes.flat, views, strict=False):
        ax.imshow(image)
        ax.set_title(label, fontsize=9)
    fig.tight_layout()
    return fig
