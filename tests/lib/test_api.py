"""The package root lists the public API, every name in it resolves, and the workbench uses only it
(plus the viewer helpers of `slrs.drawing`)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_package_root_exports_the_public_api() -> None:
    import slrs

    for name in slrs.__all__:
        assert getattr(slrs, name) is not None
    assert set(slrs.__all__) <= set(dir(slrs))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        slrs.nope  # noqa: B018


def test_the_type_checkers_imports_the_lazy_table_and_all_agree() -> None:
    """`slrs/__init__.py` names each export three times (for type checkers, for `__getattr__`, in `__all__`)."""
    import slrs

    tree = ast.parse((ROOT / "slrs" / "__init__.py").read_text())
    (guard,) = [n for n in tree.body if isinstance(n, ast.If) and ast.unparse(n.test) == "TYPE_CHECKING"]
    typed = {}
    for node in guard.body:
        assert isinstance(node, ast.ImportFrom) and node.module
        for alias in node.names:
            typed[alias.asname or alias.name] = (node.module, alias.name)
    lazy = {}
    for module, names in slrs._EXPORTS.items():
        for entry in names:
            public, _, attr = entry.partition(":")
            lazy[public] = (module, attr or public)
    assert typed == lazy
    assert sorted(slrs.__all__) == sorted(lazy) and len(slrs.__all__) == len(set(slrs.__all__))


def test_importing_the_root_loads_no_submodule() -> None:
    """So `slrs --help` does not pay for numpy, fcl and trimesh; a name's module loads on first use."""
    code = ("import sys, slrs; before = sorted(m for m in sys.modules if m.startswith('slrs.'));"
            "slrs.SlrsError; print(before, 'slrs.core.errors' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout
    assert out.split() == ["[]", "True"]


def test_drawing_helpers_are_not_in_the_root() -> None:
    import slrs
    import slrs.drawing

    assert not set(slrs.__all__) & set(slrs.drawing.__all__)
    for name in slrs.drawing.__all__:
        assert getattr(slrs.drawing, name) is not None


def test_the_workbench_uses_only_the_public_api() -> None:
    """app/ imports slrs through the package root and `slrs.drawing`, and only names they export."""
    import slrs
    import slrs.drawing

    allowed = {"slrs": set(slrs.__all__), "slrs.drawing": set(slrs.drawing.__all__)}
    used: dict[str, set[str]] = {module: set() for module in allowed}
    for path in sorted((ROOT / "app").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "slrs":
                assert node.module in allowed, f"{path.name} imports from {node.module}"
                used[node.module] |= {a.name for a in node.names}
            elif isinstance(node, ast.Import):
                assert all(a.name in ("slrs", "slrs.drawing") or not a.name.startswith("slrs.")
                           for a in node.names), path.name
    for module, names in used.items():
        assert names and names <= allowed[module], (module, names - allowed[module])


def test_the_api_reference_documents_every_public_name() -> None:
    """docs/api/ renders each root name (`::: slrs.NAME`) or names it in its text, and all of slrs.drawing."""
    import re

    import slrs

    text = "\n".join(p.read_text() for p in sorted((ROOT / "docs" / "api").glob("*.md")))
    shown = set(re.findall(r"^::: slrs\.(\w+)", text, re.M)) | set(re.findall(r"`slrs\.(\w+)`", text))
    assert set(slrs.__all__) - shown == set()
    assert "drawing" in shown
