"""The workbench in a real headless Chromium: it loads, a mouse drag of a cylinder recolours edges, Step grows the tree.

Screenshots go to test-artifacts/ (workbench_loaded, workbench_after_drag, workbench_tree).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pytest
import viser
from playwright.sync_api import Page
from slrs_app.workbench import Workbench

from slrs.spite.labels import Spite
from tests.app.browser import (
    drag,
    hide_toasts,
    poll_until,
    project_many,
    project_to_screen,
    screenshot,
    tree_nodes_drawn,
    wait_for_nodes,
)

pytestmark = pytest.mark.browser

GIZMO_SCALE = 0.12  # SceneView's transform-control size: arrow length in world units
SCENE_NODES = ("/shelf/board", "/robot", "/roadmap/edges", "/objects/red/body", "/goals/red", "/placements")

# A cheap fingerprint of a node's props as the page holds them (changes when new arrays arrive).
PROPS_SUM_JS = """([name, key]) => {
  const s = window.__viserSceneTree.getState()[name];
  if (!s) return null;
  const a = s.message.props[key];
  let t = a.length;
  for (let i = 0; i < a.length; i += 7) t += a[i] * ((i % 13) + 1);
  return t;
}"""


def open_workbench(page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> Page:
    page = page_for(bench.server)
    wait_for_nodes(page, SCENE_NODES)
    hide_toasts(page)
    return page


def wait_until(cond: Callable[[], bool], timeout_s: float = 15.0) -> bool:
    return poll_until(cond, timeout_s, interval_s=0.05)


def test_page_loads_and_shows_the_scene(page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    page = open_workbench(page_for, bench)
    # The page holds the edges SPITE does not call valid, exactly as the server sent them.
    n_floats = page.evaluate("() => window.__viserSceneTree.getState()['/roadmap/edges'].message.props.points.length")
    assert n_floats == np.asarray(bench.roadmap_view.edges.points).size > 0
    assert page.get_by_role("tab", name="Solver").is_visible()
    png = screenshot(page, "workbench_loaded")
    assert png.stat().st_size > 30_000, "screenshot suspiciously small (blank canvas?)"


def test_mouse_drag_of_a_cylinder_recolours_edges_and_other_tabs_see_it(
        page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    e = bench.editor
    page = open_workbench(page_for, bench)
    name = "red"
    start_place = e.layout.placement_of[name]
    c = e.layout.centres[name].copy()
    before_server = np.asarray(bench.roadmap_view.edges.points).copy()
    before_page = page.evaluate(PROPS_SUM_JS, ["/roadmap/edges", "points"])
    # Grab the gizmo's +y arrow near its tip and pull it 0.1 m further along y (one placement over).
    grab = c + [0.0, 0.8 * GIZMO_SCALE, 0.0]
    drag(page, project_to_screen(page, grab), project_to_screen(page, grab + [0.0, 0.1, 0.0]), steps=10)
    assert wait_until(lambda: e.layout.placement_of[name] not in (None, start_place)), \
        f"the drop never arrived: {name} still at {e.layout.centres[name]}"
    assert e.drag_worker.wait_idle(10.0)
    moved = e.layout.centres[name]
    assert moved[1] > c[1] + 0.05 and abs(moved[0] - c[0]) < 1e-9, moved
    after_server = np.asarray(bench.roadmap_view.edges.points)
    assert after_server.shape != before_server.shape or not np.array_equal(after_server, before_server)
    page.wait_for_function(f"(a) => ({PROPS_SUM_JS})(a) !== {before_page}", arg=["/roadmap/edges", "points"],
                           polling=100, timeout=15_000)
    mine = page.evaluate(PROPS_SUM_JS, ["/roadmap/edges", "points"])
    screenshot(page, "workbench_after_drag")
    page.close()
    # The scene is server-scoped: a tab opened now shows the same move and the same edges. (Keeping two
    # tabs open during the drag made this test several times slower in software WebGL.)
    other_tab = open_workbench(page_for, bench)
    assert other_tab.evaluate(PROPS_SUM_JS, ["/roadmap/edges", "points"]) == mine
    pos = other_tab.evaluate(f"() => window.__viserMutable.nodeRefFromName['/objects/{name}'].position.toArray()")
    np.testing.assert_allclose(pos, moved, atol=1e-6)


def test_step_button_grows_the_tree(page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    """LRS's search (random perturbations): every step expands a node or adds a child. (The staged planner's
    steps also validate motions of nodes already drawn.)"""
    assert bench.solver_tab.strategy is not None
    bench.solver_tab.strategy.value = "random"
    page = open_workbench(page_for, bench)
    page.get_by_role("tab", name="Solver").click()
    step = page.get_by_role("button", name="Step", exact=True)
    counts: list[int] = []
    for _ in range(3):
        before = len(bench.tree_view.nodes)
        step.click()
        # The click reaches the server asynchronously: wait until the server's tree has grown and the page
        # draws exactly the server's nodes.
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline:
            n = len(bench.tree_view.nodes)
            if n > before and tree_nodes_drawn(page) == n:
                break
            time.sleep(0.1)
        counts.append(len(bench.tree_view.nodes))
        assert tree_nodes_drawn(page) == counts[-1] > before, (before, counts)
    assert counts[0] >= 1 and counts[-1] > counts[0], counts
    screenshot(page, "workbench_tree")


def test_the_page_shows_the_workbench_view_even_if_opened_while_the_workspace_loads(
        page_for: Callable[[viser.ViserServer], Page], viser_server: viser.ViserServer, bench: Workbench) -> None:
    from slrs_app.views.camera import camera_pose

    page = page_for(viser_server)  # connected before the workbench exists: viser's default view
    ws = bench.editor.ws
    position, look_at = camera_pose(ws)
    assert project_to_screen(page, look_at) != pytest.approx((640.0, 360.0), abs=20.0)
    Workbench(viser_server, ws, Spite.build(ws))
    # The workbench's look-at point comes to the middle of the canvas, seen from the workbench's distance.
    deadline = time.monotonic() + 15.0
    while time.monotonic() < deadline and project_to_screen(page, look_at) != pytest.approx((640.0, 360.0), abs=2.0):
        time.sleep(0.1)
    assert project_to_screen(page, look_at) == pytest.approx((640.0, 360.0), abs=2.0)
    dist = page.evaluate("""() => { const m = window.__viserMutable; const root = m.nodeRefFromName[""];
        root.updateWorldMatrix(true, false);
        const p = m.camera.position.clone().applyMatrix4(root.matrixWorld.clone().invert()); return p.toArray(); }""")
    np.testing.assert_allclose(dist, position, atol=1e-3)


def test_the_initial_view_shows_arm_shelf_and_tree_beside_the_panel_at_both_window_sizes(
        page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    """At 1280x720 and 1440x900 (a taller window sees less to the sides), every corner of the shelf, of the arm's
    bodies at home and of the search tree's area projects inside the canvas and left of the control panel, as
    the page lays the panel out."""
    from slrs_app.views.camera import framed_points

    page = open_workbench(page_for, bench)
    points = framed_points(bench.editor.ws)
    for width, height in ((1280, 720), (1440, 900)):
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(500)
        panel_left = page.get_by_role("tab", name="Scene").bounding_box()["x"]  # type: ignore[index]
        assert width - 450 < panel_left < width - 300, panel_left
        xyz = project_many(page, points)
        assert np.all(np.abs(xyz[:, 2]) <= 1.0), xyz[np.abs(xyz[:, 2]) > 1.0]  # all within the depth range
        xy = xyz[:, :2]
        assert xy[:, 0].min() > 0 and xy[:, 0].max() < panel_left, (width, xy[:, 0].min(), xy[:, 0].max())
        assert xy[:, 1].min() > 0 and xy[:, 1].max() < height, (height, xy[:, 1].min(), xy[:, 1].max())
        screenshot(page, f"workbench_framed_{width}")


def test_choosing_a_strategy_and_reachability_in_the_page_reaches_the_solver(
        page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    """A user picks 'staged' and 'grasp' in the Solver tab's dropdowns and presses Run to end: the server's
    run uses them, and the statistics the page shows say so."""
    page = open_workbench(page_for, bench)
    page.get_by_role("tab", name="Solver").click()
    for label, option in (("Strategy", "staged"), ("Reachability", "grasp")):
        page.get_by_role("combobox", name=label).click()
        page.get_by_role("option", name=option, exact=True).click()
    assert wait_until(lambda: (bench.session.strategy, bench.session.reachability) == ("staged", "grasp"))
    page.get_by_role("button", name="Run to end").click()
    assert wait_until(lambda: bench.session.result is not None, 120.0)
    stats = bench.session.result.stats
    assert (stats.strategy, stats.reachability) == ("staged", "grasp") and stats.solved, stats
    page.get_by_text("staged, grasp").wait_for(timeout=15_000)
    screenshot(page, "workbench_staged_strategy")
