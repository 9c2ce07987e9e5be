"""Algorithm hyperparameters (``params.yaml: algos``). Learning rates live with the experiments (Table 1)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from avlib.schema import bounded


@dataclass
class ReinforceConfig:
    """REINFORCE: Monte-Carlo discounted returns, no critic."""

    gamma: float = bounded(0.95, 0.0, 1.0, doc="discount factor")
    normalize_returns: bool = True
    """Standardize the returns of each episode before the update (as the 6.S191 lab)."""
    ent_coef: float = bounded(0.0, 0.0, 1.0, doc="entropy bonus")
    max_grad_norm: float = bounded(2.0, 0.0, 1e6, lo_open=True, doc="gradient clipping")
    minibatch_size: int = bounded(256, 1, 100000, doc="steps per forward pass of the update (gradients accumulate; "
                                  "bounds memory, not the math)")


@dataclass
class A2CConfig:
    """A2C: critic advantage, parallel environment workers."""

    num_envs: int = bounded(3, 1, 64, doc="parallel environment workers (paper: 3)")
    vector: Literal["async", "sync"] = "async"
    """Workers in subprocesses (``async``, gymnasium.vector.AsyncVectorEnv) or in-process (``sync``)."""
    n_steps: int = bounded(10, 1, 100000, doc="steps per worker between updates")
    gamma: float = bounded(0.95, 0.0, 1.0, doc="discount factor")
    gae_lambda: float = bounded(1.0, 0.0, 1.0, doc="GAE lambda (1 = n-step returns)")
    vf_coef: float = bounded(0.5, 0.0, 100.0, doc="value-loss weight")
    ent_coef: float = bounded(0.0, 0.0, 1.0, doc="entropy bonus")
    max_grad_norm: float = bounded(2.0, 0.0, 1e6, lo_open=True, doc="gradient clipping")
    episode_end: Literal["update", "carry"] = "update"
    """What a protocol episode's end does to the rollout: ``update`` (Algorithm 1 line 16: learn from whatever was
    collected, however short) or ``carry`` (keep it for the next update, so every update has ``n_steps`` steps per
    worker). A2C takes one gradient step per update, so a short tail weighs like any other update."""


@dataclass
class PPOConfig:
    """PPO: clipped surrogate objective, several epochs per batch, 1 worker."""

    n_steps: int = bounded(128, 1, 100000, doc="steps collected between updates")
    epochs: int = bounded(10, 1, 1000, doc="optimisation epochs over each batch")
    minibatch_size: int = bounded(32, 1, 100000, doc="minibatch size")
    clip: float = bounded(0.2, 0.0, 1.0, lo_open=True, hi_open=True, doc="surrogate clip epsilon")
    normalize_advantage: bool = True
    """Standardize advantages within each minibatch (as SB3 and CleanRL)."""
    gamma: float = bounded(0.95, 0.0, 1.0, doc="discount factor")
    gae_lambda: float = bounded(0.9, 0.0, 1.0, doc="GAE lambda")
    vf_coef: float = bounded(0.5, 0.0, 100.0, doc="value-loss weight")
    ent_coef: float = bounded(0.0, 0.0, 1.0, doc="entropy bonus")
    max_grad_norm: float = bounded(2.0, 0.0, 1e6, lo_open=True, doc="gradient clipping")
    episode_end: Literal["update", "carry"] = "carry"
    """``carry`` (default): the rollout continues across protocol episodes and PPO updates every ``n_steps`` steps,
    the paper's "update the NN after every T steps" and SB3's schedule. ``update``: also update at every episode
    end (Algorithm 1 line 16 taken literally), which gives 10 epochs of minibatch steps on tails of a few steps
    (16 % of updates under 32 samples in a 150-episode run) with per-minibatch advantage normalization."""


@dataclass
class AlgosConfig:
    """One entry per registered algorithm."""

    reinforce: ReinforceConfig = field(default_factory=ReinforceConfig)
    a2c: A2CConfig = field(default_factory=A2CConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
