"""Optional dependencies: which pip extra provides which modules, and a clear error when one is missing.

The library's core needs none of them, so nothing imports them at module level; a command that needs
one calls `require` first and so fails in one line, before any work, instead of with a traceback.
"""

from __future__ import annotations

from collections.abc import Iterable
from importlib.util import find_spec

from slrs.core.errors import SlrsError

# Keep in step with [project.optional-dependencies] in pyproject.toml.
EXTRAS: dict[str, tuple[str, ...]] = {
    "app": ("viser", "plotly"),
    "bench": ("matplotlib", "dask", "distributed"),
}


class MissingExtraError(SlrsError):
    """A feature needs an optional dependency that is not installed."""


def missing(modules: Iterable[str]) -> list[str]:
    """The top-level modules of `modules` that cannot be imported here."""
    return [m for m in modules if find_spec(m) is None]


def require(extra: str, feature: str, modules: Iterable[str] | None = None) -> None:
    """Raise MissingExtraError naming the extra to install if one of `modules` (default: the extra's) is missing."""
    absent = missing(EXTRAS[extra] if modules is None else modules)
    if absent:
        verb = "is" if len(absent) == 1 else "are"
        raise MissingExtraError(
            f"{feature} needs {' and '.join(absent)}, which {verb} not installed; install the {extra!r} extra: "
            f"python3 -m pip install 'slrs[{extra}]' (in a checkout: python3 -m pip install -e '.[{extra}]')"
        )
