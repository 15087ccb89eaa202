"""Clicking a roadmap edge in a real headless Chromium draws its swept boxes and names the object that blocks it.

viser 1.1.1 reports no clicks on line segments, so the workbench picks with the scene click's ray. Two things
made such a click miss in tests: the click came before the client had the server's click binding (the
ScenePointerEnableMessage; viser's client exposes `__viserPointer.hasSceneClickFilter()` to wait on it), and a
click that lands on a gizmo or a panel never becomes a scene click. So the test waits for the binding and clicks
a pixel the canvas itself owns (document.elementFromPoint), on a segment no other drawn segment passes near on
screen, chosen from the page's own projection of the drawn edges: the server's ray pick must then name it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import viser
from playwright.sync_api import Page
from slrs_app.workbench import Workbench

from slrs.drawing import blocked_edges
from tests.app.browser import hide_toasts, poll_until, project_many, screenshot, wait_for_nodes, wait_for_text

pytestmark = pytest.mark.browser

SCENE_NODES = ("/shelf/board", "/robot", "/roadmap/edges", "/objects/red/body", "/placements")
ISOLATION_PX = 14.0  # no other edge's drawn segment passes this close to the clicked pixel
CANVAS_OWNS_JS = """(xys) => xys.map(([x, y]) => document.elementFromPoint(x, y) === window.__viserMutable.canvas)"""


def wait_until(cond: Callable[[], bool], timeout_s: float = 30.0) -> bool:
    return poll_until(cond, timeout_s)


def point_segment_px(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """2-D distances from point p to segments a[i]-b[i] (pixels)."""
    u = b - a
    s = np.clip(np.einsum("ij,ij->i", p - a, u) / np.maximum(np.einsum("ij,ij->i", u, u), 1e-12), 0.0, 1.0)
    return np.linalg.norm(a + u * s[:, None] - p, axis=1)


def isolated_targets(page: Page, segs: np.ndarray, owner: np.ndarray) -> list[tuple[int, float, float]]:
    """(row, x, y) of drawn segments whose on-screen midpoint the canvas owns and no other edge's segment passes
    within ISOLATION_PX of, best isolated first."""
    ends = project_many(page, segs).reshape(-1, 2, 3)
    a, b = ends[:, 0, :2], ends[:, 1, :2]
    in_depth = np.all(np.abs(ends[:, :, 2]) < 1.0, axis=1)
    mid = (a + b) / 2.0
    view = page.viewport_size or {"width": 1280, "height": 720}
    inside = in_depth & (mid[:, 0] > 20) & (mid[:, 1] > 20) & (mid[:, 0] < view["width"] - 20) & \
        (mid[:, 1] < view["height"] - 20) & (np.linalg.norm(b - a, axis=1) > 4.0)
    out = []
    for i in np.flatnonzero(inside):
        other = (owner != owner[i]) & in_depth
        d = point_segment_px(mid[i], a[other], b[other]).min() if other.any() else np.inf
        if d >= ISOLATION_PX:
            out.append((float(d), int(i)))
    out.sort(reverse=True)
    rows = [i for _, i in out[:40]]
    owns = page.evaluate(CANVAS_OWNS_JS, [mid[i].tolist() for i in rows]) if rows else []
    return [(i, float(mid[i, 0]), float(mid[i, 1])) for i, ok in zip(rows, owns) if ok]


def test_clicking_a_drawn_edge_draws_its_swept_boxes_and_names_its_blocker(
        page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    tab, rv = bench.roadmap_tab, bench.roadmap_view
    assert tab.only_blocked is not None and tab.pick is not None
    page = page_for(bench.server)
    wait_for_nodes(page, SCENE_NODES)
    hide_toasts(page)
    bench.editor.select("red")
    # The user's way in: the Roadmap tab, 'Only edges the selected object blocks', 'Click an edge to inspect it'.
    page.get_by_role("tab", name="Roadmap").click()
    page.get_by_role("checkbox", name="Only edges the selected object blocks").check()
    page.get_by_role("checkbox", name="Click an edge to inspect it").check()
    assert wait_until(lambda: bool(tab.only_blocked.value) and bool(tab.pick.value))
    red = set(int(e) for e in blocked_edges(bench.editor.spite, "red"))
    rows = rv.drawn_rows()
    assert len(rows) and set(rv.owner[rows].tolist()) <= red
    sent = np.asarray(rv.edges.points)
    # The page holds exactly the segments drawn (the only-blocked view arrived) and the click binding.
    page.wait_for_function("(n) => window.__viserSceneTree.getState()['/roadmap/edges'].message.props.points.length"
                           " === n", arg=int(sent.size), polling=100, timeout=60_000)
    page.wait_for_function("() => window.__viserPointer?.hasSceneClickFilter() === true", polling=100,
                           timeout=60_000)
    picks: list[int | None] = []  # what each scene click that reached the server picked
    pick = bench.pick_edge

    def counted(origin: np.ndarray, direction: np.ndarray) -> int | None:
        picks.append(pick(origin, direction))
        return picks[-1]

    bench.pick_edge = counted  # type: ignore[method-assign]
    targets = isolated_targets(page, rv.points[rows], rv.owner[rows])
    assert targets, "no drawn edge is isolated on screen"
    row, x, y = targets[0]
    edge = int(rv.owner[rows[row]])
    page.mouse.click(x, y)
    assert wait_until(lambda: len(picks) > 0), "the scene click never reached the server"
    assert picks == [edge] and bench.inspected == [edge], (picks, edge)
    # The page names the blocker and draws the boxes, red where red meets them, and the picked path thick.
    text = f"edge {edge} is UNKNOWN because red"
    wait_for_text(page, text, 30.0)
    wait_for_nodes(page, ("/sweep/arm", "/sweep/hit", "/sweep/edge"), 30.0)
    sweep = bench.sweep_view.sweeps[0]
    assert sweep.edge == edge and "red" in sweep.blockers and sweep.hit.any()
    picked = int((rv.owner == edge).sum())
    n_edge = page.evaluate("() => window.__viserSceneTree.getState()['/sweep/edge'].message.props.points.length")
    assert n_edge == picked * 2 * 3
    screenshot(page, "pick_edge_1280", timeout_s=1.0)  # (one capture of this scene takes seconds in software GL)
    # A click far from every drawn edge reaches the server and picks nothing: the inspection stays as it was.
    empty = (200.0, 600.0)  # bottom left, clear of the edges, the objects and viser's axes widget
    assert page.evaluate(CANVAS_OWNS_JS, [list(empty)]) == [True]
    assert point_segment_px(np.array(empty), *project_many(page, rv.points[rows])[:, :2].reshape(-1, 2, 2)
                            .transpose(1, 0, 2)).min() > 40.0
    page.mouse.click(*empty)
    assert wait_until(lambda: len(picks) == 2), picks
    assert picks[1] is None and bench.inspected == [edge]
    del bench.pick_edge
