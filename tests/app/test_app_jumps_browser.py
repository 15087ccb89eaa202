"""Jumping to what matters in a real headless Chromium: the jump buttons and their keys move the timeline to the
next / previous candidate plan, failed validation and solution, and the filter lists only those steps."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import viser
from playwright.sync_api import Page
from slrs_app.model.timeline import Landmark
from slrs_app.panels.timeline import jump_labels
from slrs_app.workbench import Workbench

from slrs import Solved
from tests.app.browser import hide_toasts, poll_until, wait_for_nodes, wait_for_text

pytestmark = pytest.mark.browser


def test_jump_buttons_keys_and_the_filtered_list(page_for: Callable[[viser.ViserServer], Page],
                                                 fresh_bench: Workbench) -> None:
    bench = fresh_bench
    page = page_for(bench.server)
    wait_for_nodes(page, ["/roadmap/edges"])
    hide_toasts(page)
    bench.editor.random_problem(0, 5)
    bench.solver_tab.algorithm.value = "lrs"
    assert bench.solver_tab.strategy is not None
    bench.solver_tab.strategy.value = "buffers"  # a run with several candidate plans and a failed motion
    s = bench.session
    while not s.finished:
        s.step()
    assert isinstance(s.result, Solved)
    tl = s.timeline
    assert tl is not None
    s.scrub(0)
    bench.show_step(0)
    candidates = [st.index for st in tl.steps if st.landmark is Landmark.CANDIDATE]
    failed = [st.index for st in tl.steps if st.landmark is Landmark.FAILED]
    assert len(candidates) >= 2 and failed, (candidates, failed)
    page.get_by_role("tab", name="Solver").click()
    # The button: the first candidate plan after step 1.
    page.get_by_role("button", name=jump_labels(Landmark.CANDIDATE)[1]).click()
    assert poll_until(lambda: bench.shown_step == candidates[0], 30.0), (bench.shown_step, candidates)
    wait_for_text(page, f"step {candidates[0] + 1} of {len(tl)}", 30.0)
    # The keys: f to the next failed validation, Shift+C back to the candidate before it, s to the solution.
    page.evaluate("() => document.activeElement && document.activeElement.blur()")  # keys go to the page
    page.keyboard.press("f")
    want = next(i for i in failed if i > candidates[0])
    assert poll_until(lambda: bench.shown_step == want, 30.0), (bench.shown_step, want)
    page.keyboard.press("Shift+C")
    back = max(i for i in candidates if i < want)
    assert poll_until(lambda: bench.shown_step == back, 30.0), (bench.shown_step, back)
    page.keyboard.press("s")
    assert poll_until(lambda: bench.shown_step == len(tl) - 1, 30.0), (bench.shown_step, len(tl))
    wait_for_text(page, "solution 1 of 1", 30.0)
    # The filter: the list holds every landmark step's sentence and no ordinary step's.
    page.get_by_text("List only these steps").click()
    marks = tl.landmarks()
    wait_for_text(page, f"{marks[-1].index + 1}. ", 30.0)
    text = page.evaluate("() => document.body.innerText")
    listed = [m for m in marks if f"{m.index + 1}. {m.landmark}: {m.sentence}" in text]
    assert len(listed) == min(len(marks), 40), (len(listed), len(marks))
    ordinary = [st for st in tl.steps if st.landmark is None and st.index < len(tl) - 5]
    assert not any(f"{st.index + 1}. {st.kind}: {st.sentence}" in text for st in ordinary)
