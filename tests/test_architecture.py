"""The import contract: dependencies point down, and no two files import each other (even lazily).

Layers, from the bottom up: the foundation (errors, geometry, config, variants, files, imageio, stages, concurrency,
version, extras) -> the stage packages -> pipeline (one photo) and photo (its reading) -> outputs and options (one
folder) -> the doors (commands, web, batch, cli). Offline training sits beside the doors. Read from the source
with ``ast``, function-level imports included, so a lazy import cannot hide a cycle or an upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import basrelief

PACKAGE = Path(basrelief.__file__).resolve().parent
STAGES = ("face", "npr", "relight", "mapping", "shape", "compress", "render", "design", "export", "prior", "frontend")
ABOVE_STAGES = ("pipeline", "photo", "outputs", "options", "commands", "web", "batch", "cli", "training")
FOUNDATION = ("errors", "geometry", "config", "variants", "files", "imageio", "stages", "version", "concurrency",
              "extras")


def _modules() -> dict[str, Path]:
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = path
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports anywhere in its source."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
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


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {name: _imports(name, path, mods) for name, path in mods.items()}


def _top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_the_graph_sees_the_package():
    g = _graph()
    assert "basrelief.pipeline" in g and "basrelief.frontend" in g["basrelief.pipeline"]
    assert "basrelief.face.align" in g["basrelief.frontend"]  # a lazy, function-level import is seen


def test_no_import_cycles_between_files():
    graph = _graph()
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
    assert not cycles, f"import cycles: {cycles}"


def test_stages_import_nothing_above_them():
    upward = [(m, d) for m, deps in _graph().items() if _top(m) in STAGES for d in deps if _top(d) in ABOVE_STAGES]
    assert not upward, f"a stage imports from above the stages: {upward}"


def test_the_foundation_imports_no_stage():
    upward = [(m, d) for m, deps in _graph().items() if _top(m) in FOUNDATION
              for d in deps if _top(d) in STAGES + ABOVE_STAGES]
    assert not upward, f"the foundation imports a stage or a door: {upward}"


def test_only_the_doors_and_training_import_training():
    users = {m for m, deps in _graph().items() if any(_top(d) == "training" for d in deps)}
    assert all(_top(m) in ("training", "commands") for m in users), users
