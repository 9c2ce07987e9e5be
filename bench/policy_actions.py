"""What a trained policy does: its evaluation action (in the policy's [-1, 1]) over whole evaluation episodes.

    .venv/bin/python bench/policy_actions.py RUN [--seeds 1000 1001]

RUN is a run folder (``avlib train --out``) or a checkpoint. For each seed it drives one evaluation episode with
the mean action, as the protocol does, and prints the episode's length, return, how it ended and the action's
mean, minimum and maximum: a policy whose action stays at one end of the box steers the same way whatever it sees.
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from torch import nn

from avlib.rollout import load_policy
from avlib.train.evaluate import drive_episode


class Recorder(nn.Module):
    """The policy, with every evaluation action it returns kept."""

    def __init__(self, policy: nn.Module) -> None:
        super().__init__()
        self.policy, self.actions = policy, []

    def mean_action(self, obs: torch.Tensor) -> torch.Tensor:
        action = self.policy.mean_action(obs)
        self.actions.append(action[0].numpy().copy())
        return action


def _fmt(values: np.ndarray) -> str:
    return " ".join(f"{v:+.3f}" for v in values)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="run folder or checkpoint")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1000, 1001], help="evaluation reset seeds")
    args = parser.parse_args()
    torch.set_num_threads(1)
    env, policy, _ = load_policy(args.run)
    try:
        for seed in args.seeds:
            recorder = Recorder(policy)
            episode = drive_episode(env, recorder, seed, torch.device("cpu"))
            actions = np.stack(recorder.actions)
            print(f"seed {seed}: {episode['steps']} steps, return {episode['return']:.1f}, {episode['terminal']}; "
                  f"action mean {_fmt(actions.mean(0))}, min {_fmt(actions.min(0))}, max {_fmt(actions.max(0))}")
    finally:
        env.close()


if __name__ == "__main__":
    main()
