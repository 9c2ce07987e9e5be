"""Algorithm hyperparameters (``params.yaml: algos``), one settings class per algorithm; :data:`avlib.algos.ALGORITHMS`
registers each with its algorithm. Learning rates live with the experiments (Table 1)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from avlib.schema import bounded

GradClip = Literal["network", "always", "never"]
"""When an on-policy update clips the gradient norm at ``max_grad_norm``: ``network`` (only for the networks
``models.clip_grad`` lists, the paper's rule), ``always`` or ``never``."""
ValueLoss = Literal["mse", "smooth_l1"]
"""The critic's loss against its targets: ``mse`` or ``smooth_l1`` (Huber with threshold 1,
``torch.nn.functional.smooth_l1_loss``)."""


@dataclass
class ReinforceConfig:
    """REINFORCE: Monte-Carlo discounted returns, no critic.

    The authors' settings (DRIVE-Sim 19f694e ``vista_nautilus/REINFORCE/collision_reinforce.py`` with
    ``vista_nautilus/helper.py``): one update per episode, ``gamma`` 0.95, returns normalised, ``max_transitions``
    300, ``grad_clip: always`` at ``max_grad_norm`` 100, no entropy.
    """

    num_envs: ClassVar[int] = 1
    vector: ClassVar[str] = "sync"

    gamma: float = bounded(0.95, 0.0, 1.0, doc="discount factor")
    normalize_returns: bool = True
    """Standardize the returns of each episode before the update (as the 6.S191 lab)."""
    ent_coef: float = bounded(0.0, 0.0, 1.0, doc="entropy bonus")
    max_grad_norm: float = bounded(2.0, 0.0, 1e6, lo_open=True, doc="gradient clipping")
    minibatch_size: int = bounded(256, 1, 100000, doc="steps per forward pass of the update (gradients accumulate; "
                                  "bounds memory, not the math)")
    max_transitions: int | None = bounded(None, 1, 10_000_000, doc="update on a random subset of at most this many "
                                          "of the episode's transitions, its returns computed and normalised over the "
                                          "whole episode first (null: all; authors: 300, DRIVE-Sim 19f694e "
                                          "vista_nautilus/REINFORCE/collision_reinforce.py max_batch_size)")
    grad_clip: GradClip = "network"
    """When to clip at ``max_grad_norm`` (authors: ``always`` at 100, DRIVE-Sim 19f694e ``vista_nautilus/helper.py``
    ``train_step``)."""


@dataclass
class A2CConfig:
    """A2C: critic advantage, parallel environment workers.

    The authors' settings (DRIVE-Sim 19f694e ``vista_nautilus/a2c/a2c.py``): 3 workers, an update every 10 vector
    steps (``n_steps`` 10; with ``protocol.rows: authors`` the workers' episodes run on across updates), n-step
    targets bootstrapped from V (``gae_lambda`` 1), ``gamma`` 0.95, no entropy, ``value_loss: smooth_l1`` with
    ``vf_coef`` 1, no clipping for the CNN (the ViT script ``a2c/transformer_a2c.py``: 2.0).
    """

    num_envs: int = bounded(3, 1, 64, doc="parallel environment workers (paper: 3)")
    vector: Literal["async", "sync"] = "async"
    """Workers in subprocesses (``async``, gymnasium.vector.AsyncVectorEnv) or in-process (``sync``)."""
    n_steps: int = bounded(10, 1, 100000, doc="steps per worker between updates")
    gamma: float = bounded(0.95, 0.0, 1.0, doc="discount factor")
    gae_lambda: float = bounded(1.0, 0.0, 1.0, doc="GAE lambda (1 = n-step returns)")
    vf_coef: float = bounded(0.5, 0.0, 100.0, doc="value-loss weight")
    ent_coef: float = bounded(0.0, 0.0, 1.0, doc="entropy bonus")
    max_grad_norm: float = bounded(2.0, 0.0, 1e6, lo_open=True, doc="gradient clipping")
    value_loss: ValueLoss = "mse"
    """The critic's loss (authors: ``smooth_l1``, weight 1, DRIVE-Sim 19f694e ``vista_nautilus/a2c/a2c.py``)."""
    grad_clip: GradClip = "network"
    """When to clip at ``max_grad_norm`` (authors: the ViT only, at 2.0: ``network`` with ``models.clip_grad: [vit]``;
    the CNN script ``a2c/a2c.py`` clips nothing)."""
    episode_end: Literal["update", "carry"] = "update"
    """What a protocol episode's end does to the rollout: ``update`` (Algorithm 1 line 16: learn from whatever was
    collected, however short) or ``carry`` (keep it for the next update, so every update has ``n_steps`` steps per
    worker). A2C takes one gradient step per update, so a short tail weighs like any other update."""


@dataclass
class PPOConfig:
    """PPO: clipped surrogate objective, several epochs per batch, 1 worker.

    The authors' settings (DRIVE-Sim fdcac1e and 19f694e ``vista_nautilus/ppo/minimal_ppo_continuous.py``): an
    update every 20 steps or at the episode's end (``n_steps`` 20, ``episode_end: update``), 10 full-batch epochs
    (``minibatch_size`` 20: the whole chunk), ``gamma`` = ``gae_lambda`` = 0.9, ``ent_coef`` 0.01, ``clip`` 0.2,
    ``vf_coef`` 1 with ``value_loss: smooth_l1`` and ``value_target: td``, ``normalize_advantage`` off,
    ``advantages: every_epoch``, ``grad_clip: never``.
    """

    num_envs: ClassVar[int] = 1  # the paper runs PPO with one worker to show its stable step
    vector: ClassVar[str] = "sync"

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
    value_loss: ValueLoss = "mse"
    """The critic's loss (authors: ``smooth_l1``, weight ``vf_coef`` 1, DRIVE-Sim fdcac1e and 19f694e
    ``vista_nautilus/ppo/minimal_ppo_continuous.py``)."""
    value_target: Literal["gae", "td"] = "gae"
    """The critic's target: ``gae`` (the lambda-return, advantage + value) or ``td`` (the one-step target
    ``r + gamma V(s')``, the authors')."""
    advantages: Literal["once", "every_epoch"] = "once"
    """When the advantages and critic targets are computed: ``once`` from the values at collection, or at the start
    of ``every_epoch`` with the current critic (the authors' ``train_net``)."""
    grad_clip: GradClip = "network"
    """When to clip at ``max_grad_norm`` (authors: ``never``; ``eps_clip`` 0.2 is the ratio clip, ``clip`` here)."""
    episode_end: Literal["update", "carry"] = "carry"
    """``carry`` (default): the rollout continues across protocol episodes and PPO updates every ``n_steps`` steps,
    the paper's "update the NN after every T steps" and SB3's schedule. ``update``: also update at every episode
    end (Algorithm 1 line 16 taken literally), which gives 10 epochs of minibatch steps on tails of a few steps
    (16 % of updates under 32 samples in a 150-episode run) with per-minibatch advantage normalization."""


@dataclass
class ReplayConfig:
    """What the off-policy family shares: one worker, a replay buffer of image frames, Polyak-averaged targets.

    Defaults follow Stable-Baselines3's SAC/TD3 (``buffer_size`` aside, sized for this machine: 30 000 frames of
    70x310x3 take 2.0 GB) and the paper's discount, so on- and off-policy runs optimise the same objective.
    """

    num_envs: ClassVar[int] = 1
    vector: ClassVar[str] = "sync"
    buffer_size: int = bounded(30000, 2, 10_000_000, doc="replay capacity in transitions (each frame stored once)")
    learning_starts: int = bounded(100, 0, 10_000_000, doc="environment steps before the first update (SB3: 100)")
    warmup: Literal["policy", "uniform"] = "policy"
    """The actions of those first steps: ``policy``, the untrained actor's exploration (its spread is
    ``models.init_sigma``, as for the on-policy Gaussian), or ``uniform`` over the action box (SB3). On the VISTA tasks
    ``uniform`` ends nearly every episode at its first step: 83 % of the curvature box lies beyond the steering-wheel
    limit."""
    batch_size: int = bounded(256, 1, 100000, doc="transitions per gradient step (SB3 and the SAC/TD3 papers: 256)")
    train_freq: int = bounded(1, 1, 100000, doc="environment steps between update rounds (SB3: 1)")
    gradient_steps: int = bounded(1, 1, 100000, doc="gradient steps per update round (SB3: 1)")
    tau: float = bounded(0.005, 0.0, 1.0, lo_open=True, doc="Polyak coefficient of the target networks (SB3, TD3 and "
                         "SAC papers: 0.005)")
    gamma: float = bounded(0.95, 0.0, 1.0, doc="discount factor (the paper's 0.95 for every algorithm; SAC/TD3 "
                           "papers: 0.99)")
    max_grad_norm: float = bounded(2.0, 0.0, 1e6, lo_open=True, doc="gradient clipping (networks in models.clip_grad)")


@dataclass
class SACConfig(ReplayConfig):
    """SAC (Haarnoja et al. 2018, the automatic-temperature version): a tanh-squashed Gaussian, twin critics."""

    autotune: bool = True
    """Learn the entropy temperature alpha towards ``target_entropy`` (SB3 ``ent_coef="auto"``); off: fixed ``alpha``."""
    alpha: float = bounded(1.0, 0.0, 100.0, lo_open=True, doc="initial (autotune) or fixed entropy temperature (SB3: 1.0)")
    alpha_lr: float | None = bounded(None, 0.0, 1.0, lo_open=True, doc="Adam learning rate of log alpha (null: the "
                                     "experiment's, as SB3 uses one rate for all; SAC paper: 3e-4)")
    target_entropy: float | None = None
    """Entropy the temperature steers towards; ``null``: minus the action dimension (the SAC paper's heuristic)."""


@dataclass
class TD3Config(ReplayConfig):
    """TD3 (Fujimoto et al. 2018): twin critics, delayed actor updates, target-policy smoothing."""

    exploration_noise: float = bounded(0.1, 0.0, 10.0, doc="std of the Gaussian exploration noise, in units of the "
                                       "action half-range (TD3 paper: 0.1)")
    policy_delay: int = bounded(2, 1, 1000, doc="critic updates per actor and target update (TD3 paper: 2)")
    target_policy_noise: float = bounded(0.2, 0.0, 10.0, doc="std of the target-policy smoothing noise (TD3 paper: 0.2)")
    target_noise_clip: float = bounded(0.5, 0.0, 10.0, doc="clip of the smoothing noise (TD3 paper: 0.5)")


@dataclass
class DDPGConfig(ReplayConfig):
    """DDPG (Lillicrap et al. 2016) as TD3's authors re-tuned it ("OurDDPG"): one critic, Gaussian exploration."""

    exploration_noise: float = bounded(0.1, 0.0, 10.0, doc="std of the Gaussian exploration noise, in units of the "
                                       "action half-range (Fujimoto et al.'s DDPG: 0.1, instead of Ornstein-Uhlenbeck)")
