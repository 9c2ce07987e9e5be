"""Display names of algorithms, networks, configurations and suites, read from where each is declared.

Algorithms and networks take their titles from their registries (:data:`avlib.algos.ALGORITHMS`,
:data:`avlib.models.NETWORKS`), suites from ``params.yaml: suites.<name>.title`` (passed in as a mapping). A name
nothing declares is shown in capitals.
"""

from __future__ import annotations

from collections.abc import Mapping

from avlib.algos import ALGORITHMS
from avlib.models import NETWORKS

FALLBACK_COLOR = "#7f7f7f"
"""Line colour of a configuration whose algorithm is not registered."""


def algorithm_title(name: str) -> str:
    """``ppo`` -> ``PPO``."""
    return ALGORITHMS[name].title if name in ALGORITHMS else name.upper()


def network_title(name: str) -> str:
    """``vit`` -> ``AC-ViT``."""
    return NETWORKS[name].title if name in NETWORKS else name.upper()


def config_title(config: str) -> str:
    """The paper's name of a configuration: ``ppo-vit`` -> ``PPO-AC-ViT``."""
    algo, _, model = config.partition("-")
    return f"{algorithm_title(algo)}-{network_title(model)}"


def config_color(config: str) -> str:
    """The line colour of a configuration: its algorithm's."""
    algo = config.partition("-")[0]
    return ALGORITHMS[algo].color if algo in ALGORITHMS else FALLBACK_COLOR


def suite_title(suite: str, titles: Mapping[str, str]) -> str:
    """``titles[suite]`` (``params.yaml: suites.<suite>.title``), else the name in capitals."""
    return titles.get(suite, suite.upper())


def suites_title(suites: list[str] | tuple[str, ...], titles: Mapping[str, str]) -> str:
    """A comparison of ``suites``: their titles joined by ``vs``."""
    return " vs ".join(suite_title(s, titles) for s in suites)
