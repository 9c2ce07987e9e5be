"""What the paper reports, as data: its Table 1 numbers and the claims its results section makes.

Kept in one place so Table 1 can print the paper's numbers beside avlib's and :mod:`avlib.analysis.claims`
can check each claim against the runs; nothing else in the package spells these numbers or claims out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PAPER_TABLE1: dict[tuple[str, str, str], tuple[float, float]] = {
    ("vista", "reinforce", "cnn"): (-0.111, 0.0788),
    ("vista", "a2c", "cnn"): (0.298, 1.599e-06),
    ("vista", "a2c", "vit"): (-0.059, 0.352),
    ("vista", "ppo", "cnn"): (0.175, 0.006),
    ("vista", "ppo", "vit"): (0.387, 2.468e-10),
}
"""Pearson r (PC) and its p-value per ``(suite, algorithm, network)``, from paper Table 1.

The paper's rows are the VISTA obstacle task (four trials of 250 episodes each, Figure 2 and Figure 1 left);
it gives no PC for Racecar A2C-ResNet50 (Figure 3 only), so that row, like any configuration the paper did
not run, has none.
"""


def paper_table1(suite: str, algo: str, model: str) -> tuple[float, float]:
    """The paper's ``(PC, p-value)`` for a configuration; ``(nan, nan)`` where paper Table 1 has no row."""
    return PAPER_TABLE1.get((suite, algo, model), (math.nan, math.nan))


@dataclass(frozen=True)
class Part:
    """One testable statement of a claim.

    ``config`` scores above ``than`` (another configuration of ``suite``), or, when ``than`` is ``None``,
    its final performance lies on the ``above`` side of the suite's convergence bar (``above=False``: it
    does not converge).
    """

    suite: str
    config: str
    than: str | None = None
    above: bool = True


@dataclass(frozen=True)
class Claim:
    """A claim of the paper's results section: a short statement, the paper's words, and its parts."""

    key: str
    text: str
    quote: str
    parts: tuple[Part, ...]


PAPER_CLAIMS: tuple[Claim, ...] = (
    Claim("a", "PPO and A2C learn better than REINFORCE on VISTA with the CNN",
          "PPO and A2C performed best, having the highest average reward. REINFORCE, on the other hand, had the "
          "lowest cumulative average reward.",
          (Part("vista", "ppo-cnn", "reinforce-cnn"), Part("vista", "a2c-cnn", "reinforce-cnn"))),
    Claim("b", "PPO scores above A2C under AC-ViT",
          "a noteworthy observations is that PPO outperformed A2C on average.",
          (Part("vista", "ppo-vit", "a2c-vit"),)),
    Claim("c", "AC-ViT scores below the CNN, for A2C and for PPO",
          "Overall, the models trained with AC-ViT performed worse than with CNN.",
          (Part("vista", "a2c-cnn", "a2c-vit"), Part("vista", "ppo-cnn", "ppo-vit"))),
    Claim("d", "A2C-ResNet50 does not converge on Racecar",
          "We show 500 episodes, rather than the 250 episodes shown in the previous experiment to show the lack "
          "of convergence.",
          (Part("racecar", "a2c-resnet50", above=False),)),
)
"""The paper's comparative claims (quotes from its Results section), in its order."""
