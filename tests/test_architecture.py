"""The import contract: an ordered list of layers, each importing only from the layers below it, and no two
files importing each other (even lazily).

The layers, bottom up, are the folders a newcomer reads: the core, the user's choices and the method tables, the 3D
head toolkit, the paper's stages in order, one photo's relief, its pictures, the coin's design and the solid,
offline training, and the doors. Read from the source with ``ast``, function-level imports included, so a lazy
import cannot hide a cycle or an upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import basrelief

PACKAGE = Path(basrelief.__file__).resolve().parent

# Bottom up. A module may import from its own layer's package and from any layer below; a layer of several
# packages (the doors) is ordered too, left to right.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("core", "version"),
    ("variants",), ("config",),
    ("heads",),
    ("face",), ("npr",), ("relight",), ("mapping",), ("shape",), ("compress",), ("prior",),
    ("relief",),
    ("render",), ("design",), ("export",),
    ("training",),
    ("options",), ("outputs",), ("batch",), ("web",), ("commands",), ("cli",),
)
RANK = {name: rank for rank, layer in enumerate(LAYERS) for name in layer}


def _modules(root: Path = PACKAGE) -> dict[str, Path]:
    mods = {}
    for path in root.rglob("*.py"):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = path
    return mods


def _imports(name: str, source: str, is_package: bool, mods: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports anywhere in ``source``."""
    package = name.split(".") if is_package else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            subs = [f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods]
            if subs:
                found.update(subs)
            if len(subs) < len(node.names) and target in mods:
                found.add(target)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in mods)
    return {m for m in found if m != name}


def _graph(overrides: dict[str, str] | None = None) -> dict[str, set[str]]:
    """Each module's imports; ``overrides`` gives some modules another source (a planted import)."""
    mods = _modules()
    overrides = overrides or {}
    return {name: _imports(name, overrides.get(name, path.read_text()), path.name == "__init__.py", mods)
            for name, path in mods.items()}


def _top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _violations(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """(importer, imported) pairs where the import runs up or sideways against the layers' order."""
    bad = []
    for module, deps in graph.items():
        here = _top(module)
        if here == "":  # the package's own __init__: the public API, imported lazily by name
            continue
        for dep in deps:
            there = _top(dep)
            if there != here and RANK[there] >= RANK[here]:
                bad.append((module, dep))
    return sorted(bad)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return cycles


def test_the_graph_sees_the_package():
    g = _graph()
    assert "basrelief.relief.pipeline" in g and "basrelief.relief.frontend" in g["basrelief.relief.pipeline"]
    assert "basrelief.face.align" in g["basrelief.relief.frontend"]  # a lazy, function-level import is seen


def test_every_package_has_a_layer():
    assert {_top(m) for m in _modules()} - {""} <= set(RANK), "a new package needs its place in LAYERS"


def test_no_import_cycles_between_files():
    assert not _cycles(_graph()), f"import cycles: {_cycles(_graph())}"


def test_imports_run_down_the_layers():
    assert not _violations(_graph()), f"imports against the layers' order: {_violations(_graph())}"


@pytest.mark.parametrize("module, planted", [
    ("basrelief.shape.sfs", "from ..prior.fit import fit_face"),  # a stage reaching a later stage
    ("basrelief.core.geometry", "from ..config import FRAME_SIZE"),  # the core reaching the choices
    ("basrelief.render.metal", "def f():\n    from ..export.mesh import relief_solid"),  # lazy, still upward
    ("basrelief.face.mask", "from ..npr import flow"),  # sideways, against the paper's order
])
def test_the_layer_test_fails_a_planted_upward_import(module, planted):
    path = _modules()[module]
    graph = _graph({module: path.read_text() + "\n" + planted + "\n"})
    assert any(m == module for m, _ in _violations(graph))


def test_a_planted_cycle_is_found():
    path = _modules()["basrelief.core.errors"]
    graph = _graph({"basrelief.core.errors": path.read_text() + "\nfrom .geometry import LUMA\n"})
    assert _cycles(graph)


def test_only_the_doors_import_training():
    users = {m for m, deps in _graph().items() if any(_top(d) == "training" for d in deps)}
    assert all(_top(m) in ("training", "commands") for m in users), users


def test_the_tests_ground_truth_is_not_shipped():
    assert not (PACKAGE / "training" / "groundtruth.py").exists() and not (PACKAGE / "render" / "props.py").exists()
