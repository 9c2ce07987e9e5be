"""A2C (Mnih et al. 2016, synchronous): critic advantages from parallel workers, one step per rollout."""

from __future__ import annotations

from avlib.algos.base import AuthorsRows
from avlib.algos.buffer import Batch
from avlib.algos.on_policy import OnPolicyAlgorithm, critic_loss


class A2C(OnPolicyAlgorithm):
    """``-mean(A * log pi) + vf_coef * L(V, R) - ent_coef * H`` on each ``n_steps x num_envs`` rollout (``L``: the
    settings' ``value_loss``)."""

    name = "a2c"
    authors_rows = AuthorsRows("update")
    """DRIVE-Sim 19f694e ``vista_nautilus/a2c/a2c.py``: ``test()`` after every update of ``update_interval`` steps."""

    def update(self, batch: Batch) -> dict[str, float]:
        """One gradient step on the whole rollout."""
        logp, entropy, value = self.evaluate_actions(batch.obs, batch.actions)
        pg = -(batch.advantages * logp).mean()
        vf = critic_loss(self.cfg.value_loss, value, batch.returns)
        ent = entropy.mean()
        loss = pg + self.cfg.vf_coef * vf - self.cfg.ent_coef * ent
        norm = self.step(loss)
        return {"policy_loss": pg.item(), "value_loss": vf.item(), "entropy": ent.item(), "grad_norm": norm}


