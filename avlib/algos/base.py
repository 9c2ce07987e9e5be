"""What every algorithm shares: how it declares its collector, checkpoint state and diagnostics, and the
optimizer step with gradient clipping and divergence checks.

The trainer (:mod:`avlib.train`) owns the loop of Algorithm 1 and knows no algorithm by name: an algorithm says
which collector steps its workers (:attr:`Algorithm.collector`), how it acts (:meth:`Algorithm.act`), what its
checkpoint holds (:meth:`Algorithm.state_targets`) and which diagnostics its rows carry
(:attr:`Algorithm.diagnostics`). The on-policy family lives in :mod:`avlib.algos.on_policy`, the off-policy one in
:mod:`avlib.algos.off_policy`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

import torch
from torch import nn

from avlib.models import create_policy


@dataclass(frozen=True)
class AuthorsRows:
    """What one ``episodes.csv`` row logs under ``protocol.rows: authors`` (the authors' scripts' result logs)."""

    per: Literal["episode", "update"]
    """``episode``: a row per training episode, its return under the sampled actions; ``update``: a row after every
    update, the mean return of ``protocol.test_episodes`` test episodes under sampled actions."""
    offset: float = 0.0
    """Added to the logged return (REINFORCE's first memory entry, a dummy with reward 1, is counted in it)."""
    skip_first: bool = False
    """The first training episode writes no row (the authors' PPO logs from episode 1 on)."""


class TrainingDiverged(ValueError):
    """A loss, gradient or parameter became NaN/inf; the run stops and keeps its last good checkpoint."""


class Algorithm:
    """Base class: holds the networks (``policy``: what evaluation drives through ``mean_action``) and its settings.

    Subclasses set ``name``, ``collector`` (``rollout``: :class:`avlib.train.collect.RolloutCollector`, or
    ``replay``: :class:`avlib.train.collect_replay.ReplayCollector`), ``diagnostics`` (the ``episodes.csv``
    columns their updates report) and implement :meth:`act`, :meth:`update` and :meth:`state_targets`.
    """

    name: ClassVar[str] = "base"
    collector: ClassVar[str] = "rollout"
    diagnostics: ClassVar[tuple[str, ...]] = ()
    authors_rows: ClassVar[AuthorsRows | None] = None
    """What its rows log under ``protocol.rows: authors`` (``None``: the authors ran no such algorithm)."""

    def __init__(self, policy: nn.Module, cfg: Any, lr: float, clip_grad: bool = True) -> None:
        self.policy = policy
        self.cfg = cfg
        self.clip_grad = {"network": clip_grad, "always": True, "never": False}[getattr(cfg, "grad_clip", "network")]
        """Clip the gradient norm at ``cfg.max_grad_norm``: ``clip_grad`` (the network is in ``models.clip_grad``;
        the paper: only the AC-ViT) unless the settings' ``grad_clip`` says ``always`` or ``never``."""
        self.updates = 0
        """Gradient steps so far (the ``updates`` column)."""

    @classmethod
    def build_networks(cls, model: str, obs_space: Any, act_space: Any, models_cfg: Any, cfg: Any) -> nn.Module:
        """The networks this algorithm trains, with ``model``'s image encoder (default: the Gaussian actor-critic)."""

        return create_policy(model, obs_space, act_space, models_cfg, algo=cls.name)

    def act(self, obs: torch.Tensor) -> Any:
        """The exploring action for a batch of observations, with what the collector stores beside it."""
        raise NotImplementedError

    def update(self, batch: Any) -> dict[str, float]:
        """One update on ``batch``; returns a value for some of :attr:`diagnostics`."""
        raise NotImplementedError

    def state_targets(self) -> dict[str, Any]:
        """Checkpoint key -> object with ``state_dict``/``load_state_dict`` (networks, optimizers, ...).

        ``policy`` (every network, targets included) and ``optimizer`` are required; further state goes under
        ``algorithm``.
        """
        raise NotImplementedError

    def optimize(self, optimizer: torch.optim.Optimizer, params: Iterable[torch.Tensor], loss: torch.Tensor | None,
                 max_grad_norm: float) -> float:
        """Backpropagate ``loss`` (unless gradients are already accumulated), clip, check, step ``optimizer``.

        Returns:
            The gradient norm of ``params`` (before clipping, when the algorithm clips).

        Raises:
            TrainingDiverged: the loss or gradient norm is not finite (checked before the parameters change), or
                a parameter is not finite after the step.
        """
        if loss is not None:
            self.check_finite(loss.item(), "loss")
            loss.backward()
        params = [p for p in params if p.grad is not None]
        if self.clip_grad:
            norm = float(torch.nn.utils.clip_grad_norm_(params, max_grad_norm))
        else:
            norm = float(torch.nn.utils.get_total_norm([p.grad for p in params]))
        self.check_finite(norm, "gradient norm")
        optimizer.step()
        optimizer.zero_grad(set_to_none=True)
        bad = [n for n, p in self.policy.named_parameters() if not torch.isfinite(p).all()]
        if bad:
            raise TrainingDiverged(f"{self.name}: parameter {bad[0]} became NaN/inf at update {self.updates + 1}; lower "
                                   f"the learning rate or max_grad_norm (the last good checkpoint is kept)")
        return norm

    def check_finite(self, value: float, what: str) -> None:
        """Raise :class:`TrainingDiverged` when ``value`` (a loss, a norm) is NaN/inf."""
        if not math.isfinite(value):
            raise TrainingDiverged(f"{self.name}: {what} is {value} at update {self.updates + 1}; lower the learning "
                                   f"rate or max_grad_norm (the last good checkpoint is kept)")

    def check_actions(self, actions: torch.Tensor) -> None:
        """Raise :class:`TrainingDiverged` when the policy produced a NaN/inf action."""
        if not torch.isfinite(actions).all():
            raise TrainingDiverged(f"{self.name}: the policy produced a NaN/inf action after {self.updates} updates; "
                                   f"lower the learning rate (the last good checkpoint is kept)")
