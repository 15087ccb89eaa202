"""The workbench's fixtures: throwaway viser servers, a headless Chromium driver, and workbenches and editors on
the shared workspace (tests/conftest.py). Only this folder imports viser and Playwright."""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import viser
from playwright.sync_api import Browser, Page, sync_playwright
from slrs_app.model.editor import Editor
from slrs_app.workbench import Workbench

from slrs.spite.labels import Spite
from slrs.workspace import Workspace
from tests.app.browser import (
    ARTIFACTS_DIR,
    CHROMIUM_PATH,
    launch_browser,
    open_viser_page,
    server_url,
)
from tests.app.editing import Recorder


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[Any]) -> Any:
    """Stash each phase's report on the item so fixtures can see if the test failed."""
    rep = yield
    setattr(item, f"rep_{rep.when}", rep)
    return rep


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Every test that drives Chromium carries the `browser` marker, so `-m "not browser"` leaves them all out."""
    unmarked = [i.nodeid for i in items if "browser" in getattr(i, "fixturenames", ()) and
                i.get_closest_marker("browser") is None]
    if unmarked:
        raise pytest.UsageError("tests using the browser fixture without @pytest.mark.browser: " + ", ".join(unmarked))


@pytest.fixture
def viser_server() -> Iterator[viser.ViserServer]:
    """A viser server on a free localhost port, stopped after the test."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture(scope="session")
def browser() -> Iterator[Browser]:
    """Session-wide headless system Chromium (``/usr/bin/chromium``).

    Skipped when Chromium is missing locally; under ``CI`` a missing browser is an error.
    """
    if not Path(CHROMIUM_PATH).exists():
        msg = f"{CHROMIUM_PATH} not found (install Debian's 'chromium' or run tests/run)"
        if os.environ.get("CI"):
            pytest.fail(f"CI: {msg}", pytrace=False)
        pytest.skip(msg)
    with sync_playwright() as pw:
        b = launch_browser(pw)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page_for(
    browser: Browser, request: pytest.FixtureRequest
) -> Iterator[Callable[[viser.ViserServer], Page]]:
    """Factory: ``page_for(server)`` opens a ready viser page for ``server``.

    Pages are closed at teardown; if the test failed, each page's final state is
    saved to ``test-artifacts/FAILED-<test>-<i>.png`` first.
    """
    pages: list[Page] = []

    def _open(server: viser.ViserServer) -> Page:
        page = open_viser_page(browser, server_url(server))
        pages.append(page)
        return page

    yield _open

    rep = getattr(request.node, "rep_call", None)
    failed = rep is not None and rep.failed
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name)
    for i, page in enumerate(pages):
        try:
            if failed and not page.is_closed():
                ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(ARTIFACTS_DIR / f"FAILED-{slug}-{i}.png"))
        finally:
            page.close()


@pytest.fixture(scope="module")
def bench(ws: Workspace) -> Iterator[Workbench]:
    """The workbench on the default scene, on a viser server of its own, shared by the tests of one module (its
    own SPITE, so no other module's edits reach it)."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:  # every edge drawn: these tests are about the roadmap's drawing (level of detail, picking, drag colours)
        yield Workbench(server, ws, Spite.build(ws), all_edges=True)
    finally:
        server.stop()


@pytest.fixture
def fresh_bench(ws: Workspace, spite: Spite) -> Iterator[Workbench]:
    """A workbench of the test's own on the module's workspace and SPITE (a module may override `ws`)."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:  # every edge drawn, as for `bench`
        yield Workbench(server, ws, spite, all_edges=True)
    finally:
        server.stop()


@pytest.fixture
def editor(ws: Workspace, spite: Spite) -> Editor:
    """The workbench's rules without viser, telling a Recorder what they did."""
    return Editor(ws, spite, Recorder())
