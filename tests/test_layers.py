"""The package's layers, measured from its own imports (function-level and TYPE_CHECKING too).

cli -> deck -> simulation -> coupling -> sph, fem -> materials -> base; the keyword format
(``keyword/``) and the output writers (``io/``) import nothing of the physics. A module may import
its own package and any lower layer, never a higher one nor a sibling of its layer (``sph`` and
``fem`` do not know each other), and no chain of imports returns to where it started.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

#: no communicator, part or mesh here: under mpiexec one rank runs each test (conftest)
pytestmark = pytest.mark.comm_free

PACKAGE = Path(__file__).resolve().parents[1] / "fenics_sph"

#: layer of each top-level part of the package: a module imports only lower layers and its own
LAYERS: dict[str, int] = {
    "": 0,  # fenics_sph/__init__.py
    "errors": 0,
    "parts": 0,
    "analytic": 0,
    "_numba_cache": 0,
    "_checks": 0,
    "_signals": 0,
    "_arrays": 0,
    "keyword": 1,
    "io": 1,
    "materials": 2,
    "sph": 3,
    "fem": 3,
    "coupling": 4,
    "simulation": 5,
    "deck": 6,
    "cli": 7,
}


def _modules() -> dict[str, Path]:
    """Dotted name -> file of every module of the package."""
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        parts = ["fenics_sph", *path.relative_to(PACKAGE).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        mods[".".join(parts)] = path
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> list[tuple[str, int]]:
    """(imported module, line) for every import of the package in the file, at any depth."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            for a in node.names:
                sub = f"{base}.{a.name}"
                found.append((sub if sub in mods else base, node.lineno))
    return [(m, line) for m, line in found if m == "fenics_sph" or m.startswith("fenics_sph.")]


def _group(module: str) -> str:
    return module.split(".")[1] if "." in module else ""


MODULES = _modules()
GRAPH = {m: _imports(m, p, MODULES) for m, p in MODULES.items()}


def test_the_graph_is_read() -> None:
    """The parser sees the imports a layer test stands on (a parser that saw none would pass)."""
    targets = {t for m, _ in GRAPH["fenics_sph.cli"] for t in [m]}
    assert "fenics_sph.deck.build" in targets  # a function-level import
    assert ("fenics_sph.parts", 0) not in GRAPH["fenics_sph.io.history"]
    assert any(t == "fenics_sph.parts" for t, _ in GRAPH["fenics_sph.io.history"])  # TYPE_CHECKING
    assert sum(len(v) for v in GRAPH.values()) > 200
    assert set(map(_group, MODULES)) == set(LAYERS)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_only_lower_layers(module: str) -> None:
    """Each import goes to the module's own package or to a strictly lower layer."""
    own = _group(module)
    bad = [
        f"{MODULES[module].relative_to(PACKAGE.parent)}:{line}: imports {target} "
        f"(layer {LAYERS[_group(target)]} {_group(target) or 'fenics_sph'!r}, "
        f"above or beside layer {LAYERS[own]} {own or 'fenics_sph'!r})"
        for target, line in GRAPH[module]
        if _group(target) != own and LAYERS[_group(target)] >= LAYERS[own]
    ]
    assert not bad, "\n".join(bad)


def _cycles(edges: dict[str, list[str]]) -> list[list[str]]:
    """The strongly connected components of more than one node (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for m in sorted(edges):
        if m not in index:
            visit(m)
    return sorted(cycles)


def test_cycle_finder() -> None:
    """The finder sees a long cycle and a short one, and no cycle in a diamond."""
    ring = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": ["e"], "e": ["d"], "f": ["a"]}
    assert _cycles(ring) == [["a", "b", "c"], ["d", "e"]]
    assert _cycles({"a": ["b", "c"], "b": ["d"], "c": ["d"], "d": []}) == []


def test_no_import_cycle() -> None:
    """No module reaches itself through imports (lazy ones included)."""
    edges = {m: sorted({t for t, _ in GRAPH[m] if t in MODULES and t != m}) for m in MODULES}
    assert not _cycles(edges), f"import cycles: {_cycles(edges)}"
