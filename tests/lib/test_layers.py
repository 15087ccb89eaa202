"""Imports point one way: down the library's layers, and from the workbench into slrs' public API only.

Read from the source with `ast` (nothing is imported), so the check is fast and sees every import: at module
level, inside functions and under `TYPE_CHECKING`. The layer order is written here once; docs/architecture.md
describes it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# slrs' layers, bottom to top: a module may import its own layer and those below it.
LAYERS = ("core", "geometry", "model", "validity", "grasping", "roadmap", "workspace", "spite", "rearrange",
          "bench", "cli")
# Modules that gather names from every layer for users; no library module may import them.
FACADES = ("slrs", "slrs.drawing")
# What the workbench may import from the library.
PUBLIC = FACADES


def module_name(path: Path, src: Path, package: str) -> str:
    rel = path.relative_to(src).with_suffix("")
    parts = [package, *rel.parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path, name: str) -> Iterator[tuple[int, str, tuple[str, ...]]]:
    """(line, imported module, names imported from it) for every import in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, ()
        elif isinstance(node, ast.ImportFrom):
            mod = node.module or ""
            if node.level:
                base = package.split(".")
                mod = ".".join(base[: len(base) - node.level + 1] + ([mod] if mod else []))
            yield node.lineno, mod, tuple(a.name for a in node.names)


def package_graph(src: Path, package: str) -> dict[str, list[tuple[int, str]]]:
    """Every module of the package -> the modules of the same package it imports (with the line).

    `from a.b import c` imports the module a.b.c where there is one (else a.b, for a name defined there)."""
    names = {module_name(p, src, package): p for p in sorted(src.rglob("*.py"))}
    graph: dict[str, list[tuple[int, str]]] = {}
    for name, path in names.items():
        found = set()
        for line, mod, items in imports_of(path, name):
            subs = [f"{mod}.{i}" for i in items if f"{mod}.{i}" in names]
            for dep in subs or [mod]:
                if dep in names and dep != name:
                    found.add((line, dep))
        graph[name] = sorted(found)
    return graph


def layer_of(module: str) -> int | None:
    """The index of a slrs module's layer in LAYERS; None for a facade."""
    if module in FACADES:
        return None
    part = module.split(".")[1]
    if part not in LAYERS:
        raise AssertionError(f"{module}: its layer {part!r} is not in the layer order {LAYERS}")
    return LAYERS.index(part)


def upward_imports(graph: dict[str, list[tuple[int, str]]]) -> list[str]:
    """'a:line imports b' for every import of a higher layer, or of a facade, by a library module."""
    bad = []
    for mod, deps in graph.items():
        here = layer_of(mod)
        if here is None:
            continue
        for line, dep in deps:
            there = layer_of(dep)
            if there is None or there > here:
                what = "a facade" if there is None else f"layer {LAYERS[there]!r}"
                bad.append(f"{mod}:{line} (layer {LAYERS[here]!r}) imports {dep} ({what})")
    return bad


def cycles(graph: dict[str, list[tuple[int, str]]]) -> list[list[str]]:
    """The import circles (strongly connected components of more than one module, or a module importing
    itself), each as its modules in order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:  # Tarjan's algorithm; the graphs are a few hundred modules deep at most
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on.add(v)
        for _, w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_library_imports_point_down_the_layers() -> None:
    graph = package_graph(ROOT / "slrs", "slrs")
    assert len(graph) > 40
    assert upward_imports(graph) == []


def test_library_has_no_import_circle() -> None:
    assert cycles(package_graph(ROOT / "slrs", "slrs")) == []


def test_library_never_imports_the_workbench() -> None:
    bad = [f"{p}:{line} imports {mod}" for p in sorted((ROOT / "slrs").rglob("*.py"))
           for line, mod, _ in imports_of(p, module_name(p, ROOT / "slrs", "slrs")) if mod.split(".")[0] == "slrs_app"]
    assert bad == []


def test_workbench_uses_only_the_public_api() -> None:
    bad = []
    for p in sorted((ROOT / "app").rglob("*.py")):
        for line, mod, _ in imports_of(p, module_name(p, ROOT / "app", "slrs_app")):
            top = mod.split(".")[0]
            if top == "slrs" and mod not in PUBLIC and mod.rpartition(".")[0] not in PUBLIC:
                bad.append(f"{p.relative_to(ROOT)}:{line} imports {mod}")
    assert bad == []


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    src = tmp_path / "slrs"
    for rel, text in files.items():
        f = src / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(text)
    return src


@pytest.mark.parametrize("where", ["module level", "inside a function", "under TYPE_CHECKING"])
def test_the_checks_find_an_upward_import_and_a_circle(tmp_path: Path, where: str) -> None:
    """The checker itself: an upward import and a circle are found wherever the import stands."""
    up = {"module level": "from slrs.rearrange.solver import Solver\n",
          "inside a function": "def f():\n    from slrs.rearrange import solver\n",
          "under TYPE_CHECKING": "from typing import TYPE_CHECKING\n"
                                 "if TYPE_CHECKING:\n    import slrs.rearrange.solver\n"}
    src = _tree(tmp_path, {"__init__.py": "", "geometry/__init__.py": "", "rearrange/__init__.py": "",
                           "geometry/obb.py": up[where] + "from . import bvh\n",
                           "geometry/bvh.py": "from slrs.geometry.obb import x\n",
                           "rearrange/solver.py": "from slrs.geometry import obb\n"})
    graph = package_graph(src, "slrs")
    found = upward_imports(graph)
    assert len(found) == 1 and found[0].startswith("slrs.geometry.obb:") and "slrs.rearrange.solver" in found[0]
    assert cycles(graph) == [["slrs.geometry.bvh", "slrs.geometry.obb", "slrs.rearrange.solver"]]
