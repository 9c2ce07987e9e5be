"""PPO (Schulman et al. 2017): the clipped surrogate objective, several epochs over each batch."""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from avlib.algos.buffer import Batch
from avlib.algos.on_policy import OnPolicyAlgorithm


class PPO(OnPolicyAlgorithm):
    """``epochs`` passes of shuffled minibatches over each rollout of the single worker."""

    name = "ppo"

    def update(self, batch: Batch) -> dict[str, float]:
        """Clipped-surrogate epochs; diagnostics are means over all minibatch steps."""
        n, mb, clip = len(batch), self.cfg.minibatch_size, self.cfg.clip
        stats: dict[str, list[float]] = {k: [] for k in ("policy_loss", "value_loss", "entropy", "grad_norm", "approx_kl",
                                                         "clip_frac")}
        for _ in range(self.cfg.epochs):
            order = torch.randperm(n)
            for sl in minibatches(n, mb):
                idx = order[sl].to(batch.obs.device)
                adv = batch.advantages[idx]
                if self.cfg.normalize_advantage and len(idx) > 1:
                    adv = (adv - adv.mean()) / (adv.std(correction=0) + 1e-8)
                logp, entropy, value = self.evaluate_actions(batch.obs[idx], batch.actions[idx])
                log_ratio = logp - batch.logp[idx]
                ratio = log_ratio.exp()
                pg = torch.max(-adv * ratio, -adv * ratio.clamp(1 - clip, 1 + clip)).mean()
                vf = F.mse_loss(value, batch.returns[idx])
                ent = entropy.mean()
                loss = pg + self.cfg.vf_coef * vf - self.cfg.ent_coef * ent
                stats["grad_norm"].append(self.step(loss))
                with torch.no_grad():
                    stats["approx_kl"].append(((ratio - 1) - log_ratio).mean().item())
                    stats["clip_frac"].append(((ratio - 1).abs() > clip).float().mean().item())
                stats["policy_loss"].append(pg.item())
                stats["value_loss"].append(vf.item())
                stats["entropy"].append(ent.item())
        return {k: float(np.mean(v)) for k, v in stats.items()}


def minibatches(n: int, size: int) -> list[slice]:
    """Consecutive slices of ``size`` covering ``n`` items; a trailing single item joins the previous slice.

    A minibatch of one has no spread to normalize advantages by, and BatchNorm cannot train on it.
    """
    slices = [slice(start, min(start + size, n)) for start in range(0, n, size)]
    if len(slices) > 1 and slices[-1].stop - slices[-1].start == 1:
        slices[-2:] = [slice(slices[-2].start, n)]
    return slices
