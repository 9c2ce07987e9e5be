"""Display names of algorithms, networks, configurations and suites, read from where each is declared.

Algorithms and networks take their titles from their registries (:data:`avlib.algos.ALGORITHMS`,
:data:`avlib.models.NETWORKS`), suites from ``params.yaml: suites.<name>.title`` (passed in as a mapping). A name
nothing declares is shown in capitals. A configuration that runs one of avlib's networks in place of another (a
*substitute*, ``params.yaml: experiments[*].substitute_for``) is named as one everywhere it is shown, by the
functions here.
"""

from __future__ import annotations

from collections.abc import Mapping

from avlib.algos import ALGORITHMS
from avlib.models import NETWORKS

FALLBACK_COLOR = "#7f7f7f"
"""Line colour of a configuration whose algorithm is not registered."""
ORIGINS = {"avlib": "avlib's", "authors": "the authors'"}
"""Whose design a network is (:attr:`avlib.models.NetworkEntry.origin`), in words."""


def algorithm_title(name: str) -> str:
    """``ppo`` -> ``PPO``."""
    return ALGORITHMS[name].title if name in ALGORITHMS else name.upper()


def network_title(name: str) -> str:
    """``vit`` -> ``AC-ViT``."""
    return NETWORKS[name].title if name in NETWORKS else name.upper()


def config_parts(config: str) -> tuple[str, str]:
    """``ppo-cnn_authors`` -> ``("ppo", "cnn_authors")``: a configuration's algorithm and network."""
    algo, _, model = config.partition("-")
    return algo, model


def paper_network(model: str) -> str | None:
    """The paper's network a registered network stands for (``cnn_authors`` -> ``CNN``); ``None`` if none or unknown."""
    return NETWORKS[model].paper_network if model in NETWORKS else None


def substitute_text(model: str, substitute_for: str) -> str:
    """What a substitute is: ``cnn`` for ``cnn_authors`` -> ``avlib's CNN in place of the authors'``."""
    own, other = NETWORKS.get(model), NETWORKS.get(substitute_for)
    if own and other and own.paper_network and own.paper_network == other.paper_network and own.origin != other.origin:
        whose, whom = (ORIGINS.get(net.origin, net.origin) for net in (own, other))
        return f"{whose} {own.paper_network} in place of {whom}"
    return f"{network_title(model)} in place of {network_title(substitute_for)}"


def substitute_marker(substitute_for: str) -> str:
    """The short mark of a substitute beside a configuration's name: ``substitute for cnn_authors``."""
    return f"substitute for {substitute_for}"


def network_label(model: str, substitute_for: str | None = None) -> str:
    """A network's title, and what it stands in for when it is a substitute:
    ``CNN (avlib's CNN in place of the authors')``."""
    title = network_title(model)
    return f"{title} ({substitute_text(model, substitute_for)})" if substitute_for else title


def config_title(config: str, substitute_for: str | None = None) -> str:
    """The paper's name of a configuration: ``ppo-vit`` -> ``PPO-AC-ViT``; a substitute says so:
    ``PPO-CNN (avlib's CNN in place of the authors')``."""
    algo, model = config_parts(config)
    return f"{algorithm_title(algo)}-{network_label(model, substitute_for)}"


def config_label(config: str, substitute_for: str | None = None) -> str:
    """A configuration's name in a table: ``ppo-cnn``, or ``ppo-cnn (substitute for cnn_authors)``."""
    return f"{config} ({substitute_marker(substitute_for)})" if substitute_for else config


def config_color(config: str) -> str:
    """The line colour of a configuration: its algorithm's."""
    algo = config_parts(config)[0]
    return ALGORITHMS[algo].color if algo in ALGORITHMS else FALLBACK_COLOR


def suite_title(suite: str, titles: Mapping[str, str]) -> str:
    """``titles[suite]`` (``params.yaml: suites.<suite>.title``), else the name in capitals."""
    return titles.get(suite, suite.upper())


def suites_title(suites: list[str] | tuple[str, ...], titles: Mapping[str, str]) -> str:
    """A comparison of ``suites``: their titles joined by ``vs``."""
    return " vs ".join(suite_title(s, titles) for s in suites)
