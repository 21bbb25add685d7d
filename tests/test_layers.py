"""The package's import graph goes one way down: no import from a higher layer, no cycle.

Every module under ``src/clipmotion`` is parsed (not imported), and every import it holds
counts, also those inside functions (lazy imports are still dependencies) and
``importlib.import_module("clipmotion...")`` with a literal name. The layers, lowest first,
are the stages of the data flow (docs/DESIGN.md); the top-level ``clipmotion/__init__.py``
belongs to no layer, nor do the helpers every layer may use (``clipmotion/errors.py``, ``clipmotion/seeds.py``,
``clipmotion/files.py``, ``clipmotion/hardware.py``), which import nothing of the package.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from graphlib import CycleError, TopologicalSorter
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "clipmotion"
LAYERS = ("motions", "tasks", "rewards", "envs", "data", "vision", "agents", "experiments", "cli")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def resolve(module: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module name of ``from ... import`` (relative imports included)."""
    if not node.level:
        return node.module or ""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    base = package[: len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str, path: Path) -> Iterator[tuple[int, str]]:
    """``(line, imported clipmotion module)`` for every import in the source of ``module``."""
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = resolve(module, path, node)
            # ``from pkg import sub`` imports the submodule pkg.sub when there is one
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and isinstance(node.args[0].value, str)
        ):
            names = [node.args[0].value]
        for name in dict.fromkeys(names):  # once per statement
            if name == "clipmotion" or name.startswith("clipmotion."):
                yield node.lineno, name


GRAPH = {m: sorted({name for _, name in imports(m, p) if name in MODULES and name != m}) for m, p in MODULES.items()}


def test_the_walk_sees_the_package() -> None:
    """Guards the test itself: every layer is found and the known edges are seen."""
    assert {layer(m) for m in MODULES} >= set(LAYERS)
    assert "clipmotion.experiments.run_dir" in GRAPH["clipmotion.experiments.agent_policy"]
    assert "clipmotion.data.policies" in GRAPH["clipmotion.experiments.agent_policy"]
    assert "clipmotion.experiments.agent_policy" in GRAPH["clipmotion.cli"]  # an import inside a function


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_from_a_higher_layer(module: str) -> None:
    own = layer(module)
    if own is None:  # clipmotion/__init__.py
        return
    upward = [
        f"{MODULES[module].relative_to(SRC)}:{line} imports {name} ({layer(name)} is above {own})"
        for line, name in imports(module, MODULES[module])
        if layer(name) is not None and LAYERS.index(layer(name)) > LAYERS.index(own)
    ]
    assert not upward, "\n".join(upward)


@pytest.mark.parametrize("module", sorted(m for m in MODULES if layer(m) is None and m != "clipmotion"))
def test_modules_outside_the_layers_import_nothing_of_the_package(module: str) -> None:
    """The helpers outside the layers (errors, files, seeds, hardware) may be used by every layer, so they use none."""
    assert [name for _, name in imports(module, MODULES[module])] == []


def test_no_import_cycle() -> None:
    """No module reaches itself through imports, and no layer through other layers."""
    try:
        TopologicalSorter(GRAPH).prepare()
    except CycleError as e:
        pytest.fail(f"import cycle: {' -> '.join(e.args[1])}")
    layers: dict[str, set[str]] = {name: set() for name in LAYERS}
    for m, imported in GRAPH.items():
        for n in imported:
            if layer(m) and layer(n) and layer(m) != layer(n):
                layers[layer(m)].add(layer(n))
    try:
        TopologicalSorter(layers).prepare()
    except CycleError as e:
        pytest.fail(f"layer cycle: {' -> '.join(e.args[1])}")
