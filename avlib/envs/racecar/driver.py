"""A scripted pure-pursuit driver for ``avlib/RacecarLane-v0``, and a demo that drives one lap.

Pure pursuit steers the rear axle onto a circle through a point ``lookahead`` metres ahead on the centre line:
curvature ``k = 2 y / L^2`` (``y`` the point's lateral offset in the car frame, ``L`` its distance), hinge angle
``atan(k x wheelbase)``. It uses the car's pose, not the camera: it is a reference driver for tests, demos and
baselines, not a learned policy.

Demo: ``python -m avlib.envs.racecar.driver --track austria --video lap.mp4``; without ``--video`` it also serves
as a throughput check (steps/s of one lap and the physics/camera/reward split per step).
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from avlib.envs.racecar.car import MAX_STEER_RAD
from avlib.envs.racecar.env import RacecarLaneEnv
from avlib.video import write_video

WHEELBASE_M = 0.325
"""Front hinge to rear axle of the MIT racecar."""


class PurePursuit:
    """Steering from the car pose towards the centre line.

    Args:
        env: an ``avlib/RacecarLane-v0`` env (wrappers are looked through).
        lookahead_m: base look-ahead distance; it grows by ``lookahead_per_mps`` per m/s of speed.
        invert: flip the steering sign (a deliberately broken driver, for tests).
    """

    def __init__(self, env: Any, lookahead_m: float = 0.6, lookahead_per_mps: float = 0.25, invert: bool = False) -> None:
        self.env = env.unwrapped
        self.lookahead_m = lookahead_m
        self.lookahead_per_mps = lookahead_per_mps
        self.sign = -1.0 if invert else 1.0
        self._hint: int | None = None

    def __call__(self) -> np.ndarray:
        """The next action (steering, plus full motor when the env also takes a motor action)."""
        xy, yaw, speed = self.env.car_pose()
        line = self.env.track
        self._hint = line.nearest_index(xy, self._hint)
        ahead = self.lookahead_m + self.lookahead_per_mps * max(speed, 0.0)
        target, _ = line.pose_at(line.s[self._hint] + ahead)
        dx, dy = target - xy
        local_y = -np.sin(yaw) * dx + np.cos(yaw) * dy
        dist2 = max(dx * dx + dy * dy, 1e-6)
        hinge = np.arctan(2.0 * local_y / dist2 * WHEELBASE_M)
        # Racecar-Gym's steering maps a to a hinge angle of -a x 0.21 rad, so a left turn is a negative action.
        steer = float(np.clip(-self.sign * hinge / MAX_STEER_RAD, -1.0, 1.0))
        action = [steer] if self.env.action_space.shape[0] == 1 else [steer, 1.0]
        return np.asarray(action, dtype=np.float32)

    def reset(self) -> None:
        """Forget the search hint (call after ``env.reset``)."""
        self._hint = None


class RacecarPursuit:
    """:class:`PurePursuit` as a baseline policy: ``reset(env)`` binds a fresh driver, ``__call__(env)`` steers."""

    def reset(self, env: Any) -> None:
        """Bind a fresh driver to ``env`` (it keeps a search hint along the centre line)."""
        self.driver = PurePursuit(env)

    def __call__(self, env: Any) -> np.ndarray:
        return self.driver()


def drive(env: Any, driver: PurePursuit, seed: int = 0, max_steps: int | None = None,
          frames: list | None = None) -> tuple[list[dict], float]:
    """Run one episode with ``driver``; returns every step's info and the episode return.

    ``frames``, when given, receives ``env.render()`` of every 4th step (25 fps).
    """
    env.reset(seed=seed)
    driver.reset()
    infos, total = [], 0.0
    step = 0
    while max_steps is None or step < max_steps:
        _, reward, terminated, truncated, info = env.step(driver())
        infos.append(info)
        total += reward
        if frames is not None and step % 4 == 0:
            frames.append(env.render())
        step += 1
        if terminated or truncated:
            break
    return infos, total


def main(argv: list[str] | None = None) -> None:
    """Drive one lap with pure pursuit and print the result; optionally save a chase-camera video."""

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--track", default="austria", help="generated shape or Racecar-Gym scene folder")
    parser.add_argument("--track-seed", type=int, default=0)
    parser.add_argument("--speed", type=float, default=2.5, help="given speed, m/s")
    parser.add_argument("--invert", action="store_true", help="flip the steering (it should crash)")
    parser.add_argument("--video", default=None, help="write a chase-camera mp4 here")
    parser.add_argument("--image-size", type=int, default=128, help="camera resolution (the observation)")
    parser.add_argument("--ground", default="homography", choices=["homography", "pybullet"], help="floor drawing")
    parser.add_argument("--max-steps", type=int, default=3000, help="episode time limit")
    args = parser.parse_args(argv)
    env = RacecarLaneEnv(render_mode="rgb_array" if args.video else None, track=args.track, track_seed=args.track_seed,
                         target_speed=args.speed, image_size=args.image_size, ground=args.ground,
                         max_episode_steps=args.max_steps)
    frames: list | None = [] if args.video else None
    env.reset(seed=0)  # the first reset loads the car; keep it out of the timing
    start = time.perf_counter()
    infos, total = drive(env, PurePursuit(env, invert=args.invert), frames=frames)
    wall = time.perf_counter() - start
    last = infos[-1]
    print(f"track {args.track} ({env.track.length:.1f} m): {len(infos)} steps ({len(infos) * 0.01:.1f} s), "
          f"terminal {last['terminal']}, completion {last['completion']:.3f}, return {total:.3f}, "
          f"max |lateral| {max(abs(i['lateral_m']) for i in infos):.2f} m")
    split = ", ".join(f"{k} {v / len(infos) * 1e3:.3f}" for k, v in env.step_timings.items())
    print(f"{args.image_size}x{args.image_size}, ground {args.ground}: {len(infos) / wall:.0f} steps/s including the "
          f"driver{' and video frames' if frames else ''}; ms per step: {split}")
    if frames:
        write_video(frames, args.video, fps=25)
        print(f"wrote {args.video}")
    env.close()


if __name__ == "__main__":
    main()
