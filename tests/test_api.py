"""The package root lists the public API and every name in it resolves."""

from __future__ import annotations

import pytest


def test_package_root_exports_the_public_api() -> None:
    import slrs

    for name in slrs.__all__:
        assert getattr(slrs, name) is not None
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        slrs.nope  # noqa: B018
