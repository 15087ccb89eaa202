"""LRS and sLRS side by side in a real headless Chromium: one control steps both trees together, and the magenta
divergence mark sits on the node of the first step where the two solvers' event streams differ, which the test
finds itself from the two solvers' own event lists (screenshot in test-artifacts/compare_1280.png)."""

from __future__ import annotations

from collections.abc import Callable, Hashable

import numpy as np
import pytest
import viser
from playwright.sync_api import Page
from slrs_app.workbench import Workbench

from slrs import Event, Solver, Spite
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

def wait_until(cond: Callable[[], bool], timeout_s: float = 60.0) -> bool:
    return poll_until(cond, timeout_s)


def what_it_did(ev: Event) -> tuple[Hashable, ...]:
    """The test's own reading of an event: its type, the node it is about and the action into that node (never
    the weights, which differ by design), and for node-less events what they name."""
    node = getattr(ev, "node", None)
    key: tuple[Hashable, ...] = (type(ev).__name__,)
    if node is not None:
        key += (node.id, node.parent, node.moved, node.from_p, node.to_p)
    for field in ("nodes", "pruned", "reason", "source", "obj", "buffer"):
        if hasattr(ev, field) and not (field == "reason" and type(ev).__name__ == "ActionFailed"):
            key += (getattr(ev, field),)
    plan = getattr(ev, "plan", None)
    if plan is not None:
        key += (tuple(plan.node_ids),)
    return key


def nodes_after(events: list[Event], k: int) -> int:
    """How many tree nodes the events up to step k name (each node appears with the first event about it)."""
    j = min(k, len(events) - 1)
    return len({ev.node.id for ev in events[: j + 1] if getattr(ev, "node", None) is not None})


def test_side_by_side_trees_step_together_and_the_divergence_is_marked_where_the_streams_first_differ(
        page_for: Callable[[viser.ViserServer], Page], bench: Workbench) -> None:
    ws = bench.editor.ws
    problem = bench.editor.solver_problem()
    assert bench.solver_tab.strategy is not None
    bench.solver_tab.strategy.value = "random"  # the algorithms as published: LRS's perturbations in both
    seed, budget = int(bench.solver_tab.solver_seed.value), float(bench.solver_tab.budget.value)
    events = {alg: list(Solver(ws, problem, alg, budget, seed, spite=Spite.build(ws), strategy="random").events())
              for alg in ("lrs", "slrs")}
    a, b = events["lrs"], events["slrs"]
    d = next(i for i, (x, y) in enumerate(zip(a, b)) if what_it_did(x) != what_it_did(y))
    assert 1 < d < min(len(a), len(b)), d  # (the default problem's searches part after a shared start)

    page = page_for(bench.server)
    wait_for_nodes(page, ["/roadmap/edges"])
    hide_toasts(page)
    page.get_by_role("tab", name="Solver").click()
    page.get_by_text("LRS vs sLRS", exact=True).click()
    page.get_by_role("button", name="Compare on this problem").click()
    assert wait_until(lambda: bench.paired is not None, 120.0), "the comparison never arrived"
    run = bench.paired
    assert run is not None and run.divergence == d
    assert [len(run.events[alg]) for alg in ("lrs", "slrs")] == [len(a), len(b)]

    def shows(k: int) -> None:
        """Both trees in the page are at shared step k: each with its own run's nodes after its step k."""
        assert wait_until(lambda: bench.compare_step == k), (bench.compare_step, k)
        for alg, evs in events.items():
            want = nodes_after(evs, k)
            assert wait_until(lambda p=f"/compare/{alg}", n=want: tree_nodes_drawn(page, p) == n), \
                (alg, k, tree_nodes_drawn(page, f"/compare/{alg}"), want)
        wait_for_text(page, f"step {k + 1} of {len(run)}")

    shows(0)
    # The solver's own tree gives way to the two compared ones.
    assert page.evaluate("() => window.__viserMutable.nodeRefFromName['/tree'].visible") is False
    assert page.evaluate("() => window.__viserMutable.nodeRefFromName['/compare/slrs'].visible") is True
    page.get_by_role("button", name="both forward \u25b6").click()
    shows(1)
    assert node_world(page, "/compare/lrs/mark") is None  # not parted yet: no mark
    page.get_by_role("button", name="to the divergence").click()
    shows(d)
    wait_for_text(page, f"The searches part at step {d + 1}")
    for alg, evs in events.items():
        node = getattr(evs[d], "node", None)
        assert node is not None
        at = bench.compare_views[alg].position_of(node.id)
        assert at is not None
        assert wait_until(lambda n=f"/compare/{alg}/mark": node_world(page, n) is not None)
        np.testing.assert_allclose(node_world(page, f"/compare/{alg}/mark"), at, atol=1e-4)
    screenshot(page, "compare_1280", timeout_s=1.0)
    page.get_by_role("button", name="\u25c0 both back").click()
    shows(d - 1)
    assert wait_until(lambda: node_world(page, "/compare/slrs/mark") is None)  # before the parting: none
