"""Lessons in a real headless Chromium: each shipped lesson is opened from the Lessons tab and walked to its end
with Next, and at every stop the server shows what the stop names (the run's step on the timeline, or both
compared trees at the shared step) while the page shows the stop's heading and caption. One stop per lesson is
saved as a 1280x720 screenshot (test-artifacts/lesson-NAME.png; the documentation's come from these)."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest
import viser
from playwright.sync_api import Page
from slrs_app.model.lessons import lesson_names, load_lesson, one_line
from slrs_app.workbench import Workbench

from slrs.spite.labels import Spite
from slrs.workspace import Workspace
from tests.app.browser import hide_toasts, poll_until, screenshot, wait_for_nodes, wait_for_text

pytestmark = [pytest.mark.browser, pytest.mark.slow]

SHOT = {"1-reachability": 2, "2-lazy-validation": 2, "3-spite": 2, "4-fig2-lrs-vs-slrs": 0,
        "5-non-monotone-dense": 4}  # the stop of each lesson the documentation shows


@pytest.fixture(scope="module")
def bench(ws: Workspace) -> Iterator[Workbench]:
    """The workbench as a class sees it: the default view, the roadmap drawing what each step is about."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield Workbench(server, ws, Spite.build(ws))
    finally:
        server.stop()


@pytest.mark.parametrize("name", lesson_names())
def test_a_lesson_walks_to_its_end_and_every_stop_shows_its_step(
        page_for: Callable[[viser.ViserServer], Page], bench: Workbench, name: str) -> None:
    lesson = load_lesson(name)
    n = len(lesson.spec.stops)
    page = page_for(bench.server)
    wait_for_nodes(page, ["/roadmap/edges"])
    hide_toasts(page)
    page.get_by_role("tab", name="Lessons").click()
    page.get_by_role("combobox", name="Lesson").click()
    page.get_by_role("option", name=f"{lesson_names().index(name) + 1}. {lesson.title}", exact=True).click()
    page.get_by_role("button", name="Open lesson").click()
    for k in range(n):
        if k > 0:
            page.get_by_role("button", name="Next \u25b6").click()
        wait_for_text(page, f"stop {k + 1} of {n}", timeout_s=600.0 if k == 0 else 120.0)
        state = bench.lesson_state()
        assert state is not None and state.lesson == name and state.stop == k
        wait_for_text(page, one_line(state.caption)[:60])
        if state.kind == "step":
            assert bench.shown_step == state.step and not bench.side_by_side
            assert bench.session.timeline is not None and len(bench.session.timeline) > (state.step or 0)
        elif state.kind == "compare":
            assert bench.side_by_side and bench.compare_step == state.shared_step
        elif state.kind == "inspect":
            assert bench.inspected == [state.edge]
        if k == SHOT[name]:
            assert poll_until(lambda: page.evaluate(
                "() => window.__viserMutable.nodeRefFromName['/roadmap/edges'] != null"), 30.0)
            screenshot(page, f"lesson-{name}", timeout_s=3.0)
