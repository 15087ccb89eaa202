"""Fixtures every test folder shares: the default scene's workspace, the small mixed-shape scene's, and a SPITE.

Nothing here imports the workbench, viser or Playwright: the library's tests (tests/lib/) run with the library
alone; the workbench's fixtures live in tests/app/conftest.py.
"""

from __future__ import annotations

from collections.abc import Callable

import pytest

from slrs.model.scene import load_scene
from slrs.spite.labels import Spite
from slrs.workspace import Workspace, load_workspace
from tests.scenes import small_scene


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Groups for pytest-xdist's `--dist loadgroup` (tests/run): a module's tests stay on one worker, so its
    module fixtures are built once, and all browser tests share one worker, so one Chromium renders at a time."""
    for item in items:
        group = "browser" if item.get_closest_marker("browser") else item.nodeid.split("::")[0]
        item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(scope="session")
def ws() -> Workspace:
    """The default scene's workspace (built once, then loaded from the cache); tests only read it."""
    return load_workspace()


@pytest.fixture(scope="session")
def small_ws(tmp_path_factory: pytest.TempPathFactory) -> Workspace:
    """The workspace of tests.scenes.small_scene: three objects of mixed shapes among MoveIt obstacles."""
    return load_workspace(load_scene(small_scene(tmp_path_factory.mktemp("moveit"))))


@pytest.fixture(scope="session")
def front_ws() -> Workspace:
    """shelf_3x6_front's workspace: the paper's regime, where many moves have no motion."""
    return load_workspace("shelf_3x6_front")


@pytest.fixture(scope="module")
def spite(ws: Workspace) -> Spite:
    """A SPITE of `ws`, shared by the tests of one module (solvers and edits move its objects, so each module
    starts from its own)."""
    return Spite.build(ws)


@pytest.fixture
def fresh_spite(spite: Spite) -> Callable[[], Spite]:
    """Factory: a new SPITE on the module's volumes (no rebuild), with no objects placed and nothing remembered."""
    return spite.fresh
