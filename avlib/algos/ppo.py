"""PPO (Schulman et al. 2017): the clipped surrogate objective, several epochs over each batch."""

from __future__ import annotations

import numpy as np
import torch

from avlib.algos.base import AuthorsRows
from avlib.algos.buffer import Batch, RolloutBuffer, target_arrays
from avlib.algos.on_policy import OnPolicyAlgorithm, critic_loss
from avlib.algos.returns import gae, td_targets


class PPO(OnPolicyAlgorithm):
    """``epochs`` passes of shuffled minibatches over each rollout of the single worker."""

    name = "ppo"
    authors_rows = AuthorsRows("episode", skip_first=True)
    """DRIVE-Sim 19f694e ``vista_nautilus/ppo/minimal_ppo_continuous.py``: the training episode's score, written
    for ``n_epi != 0``."""

    def targets(self, buffer: RolloutBuffer, last_values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """GAE advantages and the critic's targets (``value_target``: the lambda-return or the one-step target)."""
        return self._targets(buffer.arrays(last_values))

    def _targets(self, a: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        adv, returns = gae(a["rewards"], a["values"], a["next_values"], a["terminated"], a["ends"], self.cfg.gamma,
                           self.cfg.gae_lambda)
        if self.cfg.value_target == "td":
            returns = td_targets(a["rewards"], a["next_values"], a["terminated"], self.cfg.gamma)
        return adv, returns

    def recompute_targets(self, batch: Batch) -> None:
        """Replace ``batch``'s advantages and critic targets by those of the current critic (``advantages:
        every_epoch``): its values of the rollout's states and of the states the rollout stopped in; a truncated
        episode's final state keeps the value it had at collection."""
        steps = batch.rollout
        shape = steps["rewards"].shape
        training = self.policy.training
        self.policy.eval()  # values only: BatchNorm's running statistics stay as they are
        try:
            with torch.no_grad():
                values = self.policy(batch.obs)[2].double().cpu().numpy().reshape(shape)
                last = self.policy(batch.last_obs)[2].double().cpu().numpy()
        finally:
            self.policy.train(training)
        adv, returns = self._targets(target_arrays(values, last, steps))
        batch.advantages = torch.as_tensor(adv.reshape(-1), dtype=torch.float32, device=batch.obs.device)
        batch.returns = torch.as_tensor(returns.reshape(-1), dtype=torch.float32, device=batch.obs.device)

    def update(self, batch: Batch) -> dict[str, float]:
        """Clipped-surrogate epochs; diagnostics are means over all minibatch steps."""
        n, mb, clip = len(batch), self.cfg.minibatch_size, self.cfg.clip
        stats: dict[str, list[float]] = {k: [] for k in ("policy_loss", "value_loss", "entropy", "grad_norm", "approx_kl",
                                                         "clip_frac")}
        for _ in range(self.cfg.epochs):
            if self.cfg.advantages == "every_epoch":
                self.recompute_targets(batch)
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
                vf = critic_loss(self.cfg.value_loss, value, batch.returns[idx])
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
