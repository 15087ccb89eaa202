"""LRS vs sLRS side by side, without a browser: where two event streams part (weights never count), the shared
step's counters, and the workbench's two trees following one step control (and dropped on an edit)."""

from __future__ import annotations

import dataclasses

import pytest
from slrs_app.model.compare import PairedRun, first_divergence, first_weight_difference
from slrs_app.model.timeline import ExplainContext, SearchTimeline
from slrs_app.workbench import Workbench

from slrs import (
    ActionFailed,
    ActionValidated,
    CandidatePlan,
    Expanded,
    Stats,
    TreeNode,
    Weighted,
)
from slrs.drawing import EXPANDED, OPEN
from slrs.rearrange.motion import ActionMotions


def node(i: int, parent: int | None, moved: int | None = None, status: str = OPEN, weight: float = 1.0) -> TreeNode:
    return TreeNode(i, parent, (0, 1), moved, None if moved is None else 0, None if moved is None else 3,
                    0 if parent is None else 1, status, weight)  # type: ignore[arg-type]


def stream(weight: float, last_fails: bool) -> list:
    """Expand the root, weigh two children, propose a plan, then validate (or fail) the first child's motions."""
    root = node(0, None, status=EXPANDED)
    kids = [node(1, 0, 0, weight=weight), node(2, 0, 1, weight=1.0)]
    evs = [Expanded(root, 0.0)] + [Weighted(k, k.weight, None if weight == 1.0 else 0.5, None, 0.0) for k in kids]
    evs.append(CandidatePlan((0, 1), 0.0))
    motions = ActionMotions(0, 0, 3, 0, 0, [])
    last = ActionFailed(kids[0], "no transfer", (1,), 0.0) if last_fails else ActionValidated(kids[0], motions, 0.0)
    evs.append(last)
    return evs


def test_streams_part_at_the_first_different_step_and_weights_never_count() -> None:
    lrs, slrs = stream(1.0, last_fails=True), stream(1.6, last_fails=False)
    assert first_divergence(lrs, slrs) == 4  # the motion check; the weighings (steps 1, 2) differ only in weight
    assert first_weight_difference(lrs, slrs) == 1
    assert first_divergence(lrs, lrs) is None and first_weight_difference(lrs, lrs) is None
    assert first_divergence(lrs[:3], lrs) == 3  # one a prefix of the other: they part where the shorter ends
    moved = list(slrs)
    moved[2] = dataclasses.replace(slrs[2], node=node(2, 0, 0))  # another object moved at step 2
    assert first_divergence(lrs, moved) == 2


def test_counters_follow_the_shared_step_and_a_short_run_stays_on_its_last_step() -> None:
    ctx = ExplainContext(("red", "green"), ("r0c0", "r0c1", "r0c2", "r0c3"), (3, 3))
    evs = {"lrs": stream(1.0, True), "slrs": stream(1.6, False)[:3]}
    tls = {}
    for alg, e in evs.items():
        tls[alg] = SearchTimeline(dataclasses.replace(ctx, algorithm=alg))
        for ev in e:
            tls[alg].append(ev)
    run = PairedRun(None, 0, 1.0, evs, tls, {a: Stats(a) for a in evs}, 3, 1)  # type: ignore[arg-type]
    assert len(run) == 5 and run.step_index("slrs", 4) == 2
    c = run.counters(4)
    assert c["lrs"]["motion prune"] == 1 and c["lrs"]["candidate plan"] == 1 and c["lrs"]["tree nodes"] == 3
    assert c["slrs"]["weigh"] == 2 and c["slrs"]["candidate plan"] == 0 and c["slrs"]["tree nodes"] == 3
    assert run.counters(0)["lrs"]["expand"] == 1 and run.counters(0)["lrs"]["weigh"] == 0


@pytest.mark.slow
def test_the_workbench_steps_both_trees_together_and_an_edit_drops_the_comparison(
        fresh_bench: Workbench) -> None:
    from slrs_app.model.compare import run_both

    bench = fresh_bench
    ws = bench.editor.ws
    run = run_both(ws, bench.editor.solver_problem(), 60.0, 0)
    bench.set_paired(run)
    assert bench.side_by_side and not bench.tree_view.visible
    assert all(v.visible for v in bench.compare_views.values())
    sec = bench.solver_tab.compare
    assert sec is not None and not sec.side.disabled and sec.side.value
    d = run.divergence
    assert d is not None
    for k in (0, d - 1, d, len(run) + 5):
        sec.scrub.value = k + 1  # the one slider drives both trees
        shown = min(k, len(run) - 1)
        assert bench.compare_step == shown
        for alg, view in bench.compare_views.items():
            j = run.step_index(alg, shown)
            assert [n.id for n in view.nodes] == [n.id for n in run.timelines[alg].nodes_at(j)]
            focus = run.timelines[alg].steps[d].focus
            assert (view.mark is not None) == (shown >= d), (k, view.mark)
            if view.mark is not None:
                assert view.mark[0] == focus
        assert f"step {shown + 1} of {len(run)}" in sec.steps_html.content
    sec.side.value = False  # back to the solver's tree, the pair kept
    assert bench.tree_view.visible and bench.paired is run
    sec.side.value = True
    bench.solver_tab.step_btn.value = True  # stepping the solver brings its own tree back
    assert bench.tree_view.visible and not bench.side_by_side and bench.paired is run
    bench.editor.select("red")
    bench.edited()
    assert bench.paired is None and bench.tree_view.visible and sec.side.disabled
    assert not any(v.visible for v in bench.compare_views.values())
