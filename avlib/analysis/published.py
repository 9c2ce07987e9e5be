"""What the paper reports, as data: its Table 1 numbers and the claims its results section makes.

Kept in one place so Table 1 can print the paper's numbers beside avlib's and :mod:`avlib.analysis.claims`
can check each claim against the runs; nothing else in the package spells these numbers or claims out. The paper's
rows are keyed by algorithm and *paper network* (``CNN``, ``AC-ViT``, ``ResNet50``): each registered network says
which one it stands for (:attr:`avlib.models.NetworkEntry.paper_network`), so the authors' CNN (``cnn_authors``) and
avlib's (``cnn``) both take the paper's CNN rows, and :func:`resolve_config` finds a suite's configuration of a paper
row by that mapping.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from avlib.names import config_parts, paper_network

TABLE1_SUITE = "vista"
"""The suite whose runs are the paper's Table 1 (the VISTA obstacle task as the authors' scripts ran it)."""
OTHER_READINGS = {
    "vista_text": (
        "the same experiment under avlib's previous reading of the paper's text, the Table 1 runs until the authors' "
        "scripts were found: the collision overlap divided by the car's own area (not the buffered box's), no floor "
        "on a step's reward, a new start drawn each episode, the steering-wheel limit and a 1000-step cap, a "
        "softplus policy head starting at sigma 0.010 1/m, one mean-action evaluation episode after each training "
        "episode as the row, and avlib's PPO settings and networks. They left Table 1 and are kept as they were "
        "trained"),
}
"""Suites that run :data:`TABLE1_SUITE`'s experiment under another reading of the paper, with what that reading was.
Their Table 1 rows show the paper's numbers too, for comparison, but they are not the paper's Table 1."""

PAPER_TABLE1: dict[tuple[str, str, str], tuple[float, float]] = {
    ("vista", "reinforce", "CNN"): (-0.111, 0.0788),
    ("vista", "a2c", "CNN"): (0.298, 1.599e-06),
    ("vista", "a2c", "AC-ViT"): (-0.059, 0.352),
    ("vista", "ppo", "CNN"): (0.175, 0.006),
    ("vista", "ppo", "AC-ViT"): (0.387, 2.468e-10),
}
"""Pearson r (PC) and its p-value per ``(suite, algorithm, paper network)``, from paper Table 1.

The paper's rows are the VISTA obstacle task (four trials of 250 episodes each, Figure 2 and Figure 1 left);
it gives no PC for Racecar A2C-ResNet50 (Figure 3 only), so that row, like any configuration the paper did
not run, has none.
"""


def paper_table1(suite: str, algo: str, model: str) -> tuple[float, float]:
    """The paper's ``(PC, p-value)`` for a configuration (its network mapped to the paper's, its suite to the one it
    reads, :data:`OTHER_READINGS`); ``(nan, nan)`` where paper Table 1 has no row."""
    key = (TABLE1_SUITE if suite in OTHER_READINGS else suite, algo, paper_network(model) or model)
    return PAPER_TABLE1.get(key, (math.nan, math.nan))


def same_paper_row(a: str, b: str) -> bool:
    """Whether two configurations are the same algorithm on networks that stand for the same paper network."""
    (algo_a, model_a), (algo_b, model_b) = config_parts(a), config_parts(b)
    net = paper_network(model_a)
    return algo_a == algo_b and net is not None and net == paper_network(model_b)


def resolve_config(config: str, available: Iterable[str]) -> str | None:
    """The configuration among ``available`` (one suite's) that runs the paper row ``config`` names (``a2c-cnn``):
    ``config`` itself if present, else the first with its algorithm and a network standing for the same paper
    network (``a2c-cnn_authors``); ``None`` if there is none."""
    available = list(available)
    if config in available:
        return config
    return next((c for c in available if same_paper_row(config, c)), None)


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
