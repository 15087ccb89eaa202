"""The package root lists the public API and every name in it resolves."""

from __future__ import annotations

import pytest


def test_package_root_exports_the_public_api() -> None:
    import slrs

    for name in slrs.__all__:
        assert getattr(slrs, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        slrs.nope  # noqa: B018


def test_the_workbench_uses_only_the_public_api() -> None:
    """app/ imports slrs through the package root, and only names it exports."""
    import ast
    from pathlib import Path

    import slrs

    app = Path(__file__).resolve().parents[2] / "app"
    used = set()
    for path in sorted(app.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "slrs":
                assert node.module == "slrs", f"{path.name} imports from {node.module}"
                used |= {a.name for a in node.names}
            elif isinstance(node, ast.Import):
                assert all(a.name == "slrs" or not a.name.startswith("slrs.") for a in node.names), path.name
    assert used and used <= set(slrs.__all__), used - set(slrs.__all__)
