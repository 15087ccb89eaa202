"""The search timeline in a real headless Chromium: scrubbing back and forth moves the tree, the shelf, the
robot and the explanation together, at 1280x720 and 1440x900 (screenshots in test-artifacts/)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import viser
from playwright.sync_api import Page
from slrs_app.workbench import Workbench

from slrs import Solved
from tests.app.browser import (
    hide_toasts,
    node_world,
    poll_until,
    screenshot,
    tree_nodes_drawn,
    wait_for_nodes,
    wait_for_text,
)

pytestmark = pytest.mark.browser

def wait_until(cond: Callable[[], bool], timeout_s: float = 20.0) -> bool:
    return poll_until(cond, timeout_s)


def tool_node(page: Page, tool_link: str) -> str:
    names = page.evaluate("() => Object.keys(window.__viserMutable.nodeRefFromName)")
    return next(n for n in names if n.startswith("/robot/") and n.endswith("/" + tool_link))


def check_step(page: Page, bench: Workbench, k: int) -> None:
    """The page shows step k: its tree, its sentence, its arrangement on the shelf and the arm where it is."""
    s, ws = bench.session, bench.editor.ws
    tl = s.timeline
    assert tl is not None
    assert wait_until(lambda: bench.shown_step == k), (bench.shown_step, k)
    nodes = tl.nodes_at(k)
    assert wait_until(lambda: tree_nodes_drawn(page) == len(nodes)), (tree_nodes_drawn(page), len(nodes))
    step = tl.steps[k]
    for text in (step.sentence, f"step {k + 1} of {len(tl)}"):
        wait_for_text(page, text, 15.0)
    shown = tl.node_at(k, step.shown)
    assert shown is not None
    C = ws.scene.object_centres()
    for name, p in zip(s.solver.problem.names, shown.arrangement):
        at = C[p]
        assert wait_until(lambda n=name, c=at: np.allclose(node_world(page, f"/objects/{n}"), c, atol=1e-4)), \
            name
    q = tl.robot_at(k, ws.home)
    want = ws.robot.fk(q[None], [ws.robot.tool_link])[0, 0][:3, 3]
    node = tool_node(page, ws.robot.tool_link)
    assert wait_until(lambda: np.allclose(node_world(page, node), want, atol=1e-4)), \
        (node_world(page, node), want)


def test_scrubbing_the_timeline_moves_tree_shelf_and_robot_together(
        page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    page = page_for(bench.server)
    wait_for_nodes(page, ["/roadmap/edges"])
    hide_toasts(page)
    bench.solver_tab.algorithm.value = "lrs"  # a fresh LRS session (fast; the timeline is the same for sLRS)
    s = bench.session
    while not s.finished:
        s.step()
    assert isinstance(s.result, Solved)
    tl = s.timeline
    assert tl is not None and len(tl) > 8
    validated = [st.index for st in tl.steps if str(st.kind) == "motion validated"]
    wait_for_nodes(page, ["/tree/links"])
    page.get_by_role("tab", name="Solver").click(timeout=60_000)
    back = page.get_by_role("button", name="\u25c0 back")
    forward = page.get_by_role("button", name="forward \u25b6")
    # One step back from the end (the last validated action): the arm stands where that action left it.
    k = len(tl) - 2
    assert k in validated
    back.click(timeout=60_000)
    check_step(page, bench, k)
    screenshot(page, "timeline_validated_1280")
    # The slider to the first step (keyboard Home): only the root, the arm at home; then one step forward.
    page.get_by_role("slider").first.focus()
    page.keyboard.press("Home")
    check_step(page, bench, 0)
    forward.click(timeout=60_000)
    check_step(page, bench, 1)
    page.set_viewport_size({"width": 1440, "height": 900})
    screenshot(page, "timeline_step_1440")

