"""Smoke test for the browser harness: render a scene, then drag a gizmo through the page."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np
import pytest
import viser
from playwright.sync_api import Page

from tests.app.browser import (
    drag,
    hide_toasts,
    node_to_screen,
    project_to_screen,
    screenshot,
    wait_for_node,
)

TC_POS = (0.5, 0.0, 0.2)
TC_SCALE = 1.0  # gizmo arrow length in world units (fixed=False)


@pytest.mark.browser
def test_probe_render_and_drag(
    viser_server: viser.ViserServer, page_for: Callable[[viser.ViserServer], Page]
) -> None:
    server = viser_server
    server.scene.add_box(
        "/probe_box", color=(220, 40, 40), dimensions=(0.3, 0.3, 0.3), position=(-0.5, 0.0, 0.15)
    )
    tc = server.scene.add_transform_controls("/probe_tc", scale=TC_SCALE, position=TC_POS)

    updates: list[tuple[np.ndarray, str]] = []
    ended = threading.Event()

    @tc.on_update
    def _(event: viser.TransformControlsEvent) -> None:
        updates.append((np.array(event.target.position), event.phase))
        if event.phase == "end":
            ended.set()

    page = page_for(server)
    wait_for_node(page, "/probe_box")
    wait_for_node(page, "/probe_tc")
    hide_toasts(page)
    png = screenshot(page, "probe")
    assert png.stat().st_size > 5_000, "screenshot suspiciously small (blank canvas?)"

    # Python-side projection (root up-transform applied by hand) must agree with
    # where three.js actually put the node.
    np.testing.assert_allclose(project_to_screen(page, TC_POS), node_to_screen(page, "/probe_tc"), atol=0.5)

    # Grab the +x arrow 80% along its length; drag 0.5 world units further along x.
    x0, y, z = TC_POS
    start = project_to_screen(page, (x0 + 0.8 * TC_SCALE, y, z))
    end = project_to_screen(page, (x0 + 0.8 * TC_SCALE + 0.5, y, z))
    drag(page, start, end)

    assert ended.wait(timeout=5.0), f"no drag 'end' event; got {len(updates)} updates"
    phases = [phase for _, phase in updates]
    assert phases[0] == "start" and "update" in phases, phases
    final = updates[-1][0]
    assert final[0] > x0 + 0.3, f"x barely moved: {final}"
    np.testing.assert_allclose(final[1:], (y, z), atol=1e-6)  # axis-constrained
    np.testing.assert_allclose(tc.position, final)

    # The page shows the gizmo where the server thinks it is.
    deadline = time.monotonic() + 3.0
    while True:
        moved = node_to_screen(page, "/probe_tc")
        if np.allclose(moved, project_to_screen(page, final), atol=1.0) or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    np.testing.assert_allclose(moved, project_to_screen(page, final), atol=1.0)
    screenshot(page, "probe_after_drag")
