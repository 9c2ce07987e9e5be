"""The package's import graph: layers that only import downwards, no cycle, and function-local imports only where
they keep a heavy library out of a light import (ARCHITECTURE.md).

Imports are read from the source with ``ast`` (function-local ones included, ``if TYPE_CHECKING`` blocks left out),
so a cycle hidden in a function body is found as surely as one at module level.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

from avlib import paths

LAYERS = {
    "schema": 0, "io": 0, "paths": 0, "folders": 0, "seeding": 0, "columns": 0, "spread": 0, "wording": 0,
    "video": 1, "notebook_tidy": 1,
    "models": 2, "envs": 2,
    "algos": 3, "__init__": 3,
    "names": 4,
    "plots": 5,
    "analysis": 6,
    "config": 7,
    "train": 8,
    "rollout": 9, "baselines": 9, "estimate": 9, "project_lock": 9, "console": 9, "stage_lock": 9,
    "stage_patterns": 9,
    "stages": 10, "explore": 10, "executors": 10, "lockfile": 10, "plan": 10,
    "runner": 11, "plan_text": 11,
    "profile_copy": 12,
    "reproduce": 13,
    "sweep": 14,
    "commands": 15, "bench": 15,
    "cli": 16, "__main__": 17,
}
"""Each top-level module or subpackage of ``avlib`` (``__init__``: the package itself) and its layer: a unit imports
only units of lower layers (ARCHITECTURE.md lists what each layer is)."""
READERS_OF_RESULTS = ("analysis", "plots")
"""Units that read and draw results: they never import a simulator, the trainer or a network (torch); display
names reach them through :mod:`avlib.names`."""
NEVER_READ_BY_READERS = ("envs", "train", "models", "algos", "config", "baselines", "rollout")
HEAVY = ("torch", "torchvision", "cv2", "pybullet", "shapely", "pandas", "scipy", "matplotlib", "ray", "dvc",
         "papermill", "nbformat", "IPython", "vista", "pyrender", "trimesh", "safetensors")
"""Third-party libraries that are slow to import or optional: the only reason for a function-local import."""


def _modules() -> dict[str, Path]:
    out = {}
    for file in sorted((paths.ROOT / "avlib").rglob("*.py")):
        name = ".".join(file.relative_to(paths.ROOT).with_suffix("").parts).removesuffix(".__init__")
        out[name] = file
    return out


def _imports(file: Path) -> list[tuple[str, bool, int]]:
    """``(imported module or name, inside a function, line)`` of every import of ``file`` outside TYPE_CHECKING."""
    tree = ast.parse(file.read_text())
    hidden = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)
              for n in ast.walk(node)}
    local = {id(n) for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef)
             for n in ast.walk(fn) if n is not fn}
    found = []
    for node in ast.walk(tree):
        if id(node) in hidden:
            continue
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" for a in node.names] if node.module == "avlib" else [node.module]
        else:
            continue
        found += [(name, id(node) in local, node.lineno) for name in names]
    return found


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


MODULES = _modules()
IMPORTS = {name: _imports(file) for name, file in MODULES.items()}


def _edges() -> dict[str, set[str]]:
    edges: dict[str, set[str]] = defaultdict(set)
    for module, imports in IMPORTS.items():
        for name, _, _ in imports:
            if name.startswith("avlib.") and name != "avlib.__version__" and _unit(name) != _unit(module):
                edges[_unit(module)].add(_unit(name))
    return edges


def _cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph, or ``None``."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = 2
        stack.pop()
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_every_unit_has_a_layer() -> None:
    units = {_unit(m) for m in MODULES}
    assert units == set(LAYERS), f"give {sorted(units - set(LAYERS))} a layer (or drop {sorted(set(LAYERS) - units)})"


def test_the_package_level_import_graph_has_no_cycle() -> None:
    assert _cycle(_edges()) is None, f"import cycle: {' -> '.join(_cycle(_edges()) or [])}"


def test_the_cycle_finder_finds_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}}) is None


def test_every_import_goes_down_the_layers() -> None:
    upwards = sorted(f"{a} -> {b}" for a, targets in _edges().items() for b in targets if LAYERS[b] >= LAYERS[a])
    assert not upwards, f"imports that do not go down the layers: {upwards}"


@pytest.mark.parametrize("reader", READERS_OF_RESULTS)
def test_the_result_readers_never_import_a_simulator_the_trainer_or_a_network(reader: str) -> None:
    assert not _edges()[reader] & set(NEVER_READ_BY_READERS), sorted(_edges()[reader] & set(NEVER_READ_BY_READERS))


def _loads_heavy(module: str, seen: set[str] | None = None) -> bool:
    """Whether importing ``module`` (its parent packages and its module-level imports, transitively) loads a
    :data:`HEAVY` library."""
    seen = set() if seen is None else seen
    if module in seen or module not in MODULES:
        return False
    seen.add(module)
    parents = [".".join(module.split(".")[:k]) for k in range(1, module.count(".") + 1)]
    targets = [name for name, local, _ in IMPORTS[module] if not local]
    if any(name.split(".")[0] in HEAVY for name in targets):
        return True
    return any(_loads_heavy(_module_of(name), seen) for name in [*parents, *targets] if name.startswith("avlib"))


def _module_of(name: str) -> str:
    """The module an imported ``avlib`` name lives in (``avlib.config.load`` -> ``avlib.config``)."""
    while name not in MODULES and "." in name:
        name = name.rpartition(".")[0]
    return name


def test_function_local_imports_only_keep_a_heavy_library_out() -> None:
    """A function-local import of an avlib module is allowed only where importing that module loads a heavy
    library (the CLI and the analysis stay light); anything else belongs at the top of the module."""
    light = sorted(f"{module}:{line} imports {name}" for module, imports in IMPORTS.items()
                   for name, local, line in imports
                   if local and name.startswith("avlib") and not _loads_heavy(_module_of(name)))
    assert not light, f"move these imports to the top of their modules: {light}"


def test_a_light_module_is_told_apart_from_a_heavy_one() -> None:
    assert _loads_heavy("avlib.train.loop") and _loads_heavy("avlib.analysis.pipeline")
    assert not _loads_heavy("avlib.schema") and not _loads_heavy("avlib.envs.tasks")
