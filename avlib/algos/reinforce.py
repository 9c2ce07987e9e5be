"""REINFORCE (Williams 1992): the policy gradient weighted by Monte-Carlo discounted returns, no critic."""

from __future__ import annotations

import numpy as np
import torch

from avlib.algos.base import AuthorsRows
from avlib.algos.buffer import Batch, RolloutBuffer, subset
from avlib.algos.on_policy import OnPolicyAlgorithm
from avlib.algos.returns import discounted_returns


class Reinforce(OnPolicyAlgorithm):
    """One gradient step per episode on ``-mean(G_t * log pi(a_t|s_t))``."""

    name = "reinforce"
    authors_rows = AuthorsRows("episode", offset=1.0)
    """DRIVE-Sim 19f694e ``vista_nautilus/REINFORCE/collision_reinforce.py``: ``sum(memory.rewards)``, whose first
    entry is a dummy with reward 1."""
    uses_critic = False

    def targets(self, buffer: RolloutBuffer, last_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Discounted returns, standardized over the episode when ``normalize_returns`` (variance reduction)."""
        a = buffer.arrays(last_values)
        returns = discounted_returns(a["rewards"], a["ends"], self.cfg.gamma)
        adv = returns
        if self.cfg.normalize_returns and returns.size > 1:
            adv = (returns - returns.mean()) / (returns.std() + 1e-8)
        return adv, returns

    def update(self, batch: Batch) -> dict[str, float]:
        """Accumulate the gradient over chunks of ``minibatch_size`` steps (bounds memory, same math), then step.

        With ``max_transitions``, a longer episode updates on a random subset of that many of its transitions
        (their returns computed over the whole episode), the mean taken over the subset.
        """
        limit = self.cfg.max_transitions
        if limit is not None and len(batch) > limit:
            batch = subset(batch, torch.randperm(len(batch))[:limit].to(batch.obs.device))
        n = len(batch)
        pg_total = ent_total = 0.0
        for start in range(0, n, self.cfg.minibatch_size):
            sl = slice(start, start + self.cfg.minibatch_size)
            logp, entropy, _ = self.evaluate_actions(batch.obs[sl], batch.actions[sl])
            pg = -(batch.advantages[sl] * logp).sum() / n
            ent = entropy.sum() / n
            loss = pg - self.cfg.ent_coef * ent
            self.check_finite(loss.item(), "loss")
            loss.backward()
            pg_total += pg.item()
            ent_total += ent.item()
        norm = self.step()
        return {"policy_loss": pg_total, "entropy": ent_total, "grad_norm": norm}
