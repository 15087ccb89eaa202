"""The search timeline (app/model/timeline.py) against a real LRS run with reachability prunes, a motion
prune and perturbations: the tree rebuilt from the events matches the solver's after every step, each
sentence says what its event says, highlights fade, and the tree view's level of detail keeps what matters."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from slrs_app.model.timeline import FADE_STEPS, ExplainContext, SearchTimeline, StepKind, explain
from slrs_app.model.tree_layout import labelled, node_text, visible_nodes

from slrs import (
    ActionFailed,
    ActionValidated,
    CandidatePlan,
    Expanded,
    Perturbation,
    ReachabilityPruned,
    Solved,
    Solver,
    TreeNode,
    Weighted,
    random_problem,
)
from slrs.drawing import MOTION_PRUNED, REACH_PRUNED, SPITE_PRUNED, VALIDATED
from slrs.rearrange.motion import MotionFailure, MotionStage, verify_actions
from slrs.rearrange.problem import problem_from_names


@pytest.fixture(scope="module")
def run(ws):
    """LRS on 5 random objects (seed 29): every event kind but sLRS's weights; the tree after every step."""
    problem = random_problem(ws, 5, seed=29)
    solver = Solver(ws, problem, "lrs", math.inf, 0, max_expansions=80,
                    strategy="random")  # a work bound, not seconds (needs 17)
    tl = SearchTimeline(ExplainContext.of(problem, "lrs"))
    trees = []
    for ev in solver.events():
        tl.append(ev)
        trees.append({n.id: n for n in solver.tree()})
    return ws, problem, tl, trees


def test_the_tree_rebuilt_from_events_is_the_solvers_after_every_step(run) -> None:
    _, _, tl, trees = run
    kinds = {s.kind for s in tl.steps}
    assert {StepKind.MOTION_PRUNE, StepKind.PERTURB, StepKind.REACH_PRUNE, StepKind.SOLVED} <= kinds, kinds
    for k, want in enumerate(trees):
        got = {n.id: n for n in tl.nodes_at(k)}
        # The root exists before its first event (its expansion, step 0).
        assert {i: (n.status, n.parent, n.arrangement) for i, n in got.items()} == \
            {i: (n.status, n.parent, n.arrangement) for i, n in want.items() if i in got or k > 0}, k
    # Scrubbing back gives the earlier state again (the checkpoints are not the only way there).
    assert [n.status for n in tl.nodes_at(3)] == [trees[3][i].status for i in sorted(trees[3])]


def test_each_sentence_says_what_its_event_says(run) -> None:
    _, problem, tl, _ = run
    ctx = tl.ctx
    for s in tl.steps:
        ev = s.event
        if isinstance(ev, ReachabilityPruned):
            assert s.sentence.startswith("pruned moving ") and ev.reason in s.sentence
        if isinstance(ev, Expanded | ReachabilityPruned | Weighted | ActionValidated | ActionFailed) \
                and ev.node.moved is not None:
            n = ev.node
            assert f"{problem.names[n.moved]} {ctx.placements[n.from_p]} -> {ctx.placements[n.to_p]}" in s.sentence
        if isinstance(ev, ActionFailed):
            assert s.sentence.startswith("motion validation failed") and ev.reason in s.sentence
            assert f"{len(ev.pruned)} node" in s.sentence
        if isinstance(ev, Perturbation) and ev.node is not None:
            assert problem.names[ev.obj] in s.sentence and ctx.placements[ev.buffer] in s.sentence
        if isinstance(ev, Weighted):
            assert "LRS queues moving" in s.sentence and "weight 1" in s.sentence
        if isinstance(ev, Solved):
            assert f"plan of {len(ev.plan.actions)} actions" in s.sentence
    # sLRS's weighing, on a real node: the share of SPITE-valid edges and the weight 1 / share.
    w = next(s.event for s in tl.steps if isinstance(s.event, Weighted))
    slrs = dataclasses.replace(ctx, algorithm="slrs")
    text = explain(dataclasses.replace(w, likelihood=0.62, weight=1 / 0.62), slrs)
    assert text.startswith("sLRS weighs moving ") and "62% of its transfer path is SPITE-valid, weight 1.6" in text
    assert "weight inf" in explain(dataclasses.replace(w, likelihood=0.0, weight=float("inf")), slrs)


def test_changes_are_highlighted_then_fade_and_the_arm_follows_validated_actions(run) -> None:
    ws, _, tl, _ = run
    k = next(s.index for s in tl.steps if s.kind == StepKind.MOTION_PRUNE)
    step = tl.steps[k]
    assert len(step.changed) == len(step.event.pruned) - sum(
        n.status == REACH_PRUNED for n in tl.nodes_at(k) if n.id in step.event.pruned and n.id != step.focus)
    assert all(tl.highlight(k)[i] == 1.0 for i in step.changed)
    # A node changed in step k only fades linearly and is gone FADE_STEPS steps later.
    later = {i for st in tl.steps[k + 1:k + FADE_STEPS + 1] for i in st.changed}
    lone = [i for i in step.changed if i not in later]
    assert lone and len(tl) > k + FADE_STEPS
    for j in range(FADE_STEPS):
        assert tl.highlight(k + j)[lone[0]] == pytest.approx(1.0 - j / FADE_STEPS)
    assert lone[0] not in tl.highlight(k + FADE_STEPS)
    assert all(n.status == MOTION_PRUNED for n in tl.nodes_at(k) if n.id in step.changed)
    v = next(s for s in tl.steps if isinstance(s.event, ActionValidated))
    np.testing.assert_allclose(tl.robot_at(v.index, ws.home), v.event.action.motions[-1].path[-1])
    np.testing.assert_allclose(tl.robot_at(0, ws.home), ws.home)


def test_level_of_detail_folds_pruned_leaves_and_labels_the_focused_branch(run) -> None:
    _, problem, tl, _ = run
    nodes = tl.nodes_at(len(tl) - 1)
    shown, folded = visible_nodes(nodes, collapse_pruned=True)
    pruned_leaves = [n for n in nodes if n.status in (REACH_PRUNED, MOTION_PRUNED)
                     and not any(c.parent == n.id for c in nodes)]
    assert len(shown) == len(nodes) - len(pruned_leaves) and sum(folded.values()) == len(pruned_leaves)
    sub, _ = visible_nodes(nodes, root=1)
    assert sub[0].id == 1 and sub[0].parent is None and all(n.depth >= 1 for n in sub)
    leaf = max(nodes, key=lambda n: n.depth)
    ids = labelled(nodes, leaf.id, {}, max_labels=100)
    branch, i = [], leaf.id
    while i is not None:
        branch.append(i)
        i = next(n.parent for n in nodes if n.id == i)
    assert set(branch) <= set(ids)
    ctx = tl.ctx
    assert node_text(leaf, ctx.objects, ctx.placements).startswith(problem.names[leaf.moved] + " ")


def test_the_staged_strategy_reads_as_a_goal_by_goal_plan(ws) -> None:
    """The staged strategy's steps (its plan's moves, one node each, then the candidate) on the timeline:
    the tree rebuilt from the events is the solver's, and the sentences say what that strategy does."""
    problem = random_problem(ws, 6, seed=3)
    solver = Solver(ws, problem, "lrs", math.inf, 0, strategy="staged", max_expansions=500)  # (needs 159)
    tl = SearchTimeline(ExplainContext.of(problem, "lrs", "staged"))
    for ev in solver.events():
        tl.append(ev)
    assert isinstance(tl.steps[-1].event, Solved)
    want = {n.id: (n.status, n.parent, n.arrangement) for n in solver.tree()}
    assert {n.id: (n.status, n.parent, n.arrangement) for n in tl.nodes_at(len(tl) - 1)} == want
    expands = [s for s in tl.steps if isinstance(s.event, Expanded)]
    assert expands and all("goal-by-goal plan goes on from" in s.sentence for s in expands)
    cand = [s for s in tl.steps if isinstance(s.event, CandidatePlan)]
    first = [s for s in cand if s.event.replaces is None]
    assert first and all("goal-by-goal planner's" in s.sentence for s in first)
    # the shortening pass's candidates say what they would replace
    for s in cand:
        if s.event.replaces is not None:
            assert s.sentence.startswith(f"shorter plan: the validated plan of {s.event.replaces} actions")


def _chain(n: int, branch_at: int | None = None) -> list[TreeNode]:
    """A staged plan's tree: a chain of n actions (a second chain from `branch_at`: the re-planned tail)."""
    nodes = [TreeNode(0, None, (0,), None, None, None, 0, VALIDATED, 1.0)]
    for i in range(1, n + 1):
        nodes.append(TreeNode(i, i - 1, (0,), 0, 0, 1, i, VALIDATED, 1.0))
    if branch_at is not None:
        for k, i in enumerate(range(n + 1, 2 * n + 1 - branch_at)):
            nodes.append(TreeNode(i, branch_at if k == 0 else i - 1, (0,), 0, 0, 1, branch_at + k + 1, VALIDATED, 1.0))
    return nodes


@pytest.mark.parametrize("n,branch_at", [(3, None), (19, None), (19, 5)])
def test_tree_labels_never_overlap_and_keep_the_focused_node(n: int, branch_at: int | None) -> None:
    """A 19-action chain in the tree's 0.45 m would smear 20 labels into one another: only labels whose
    boxes (as drawn) are apart are kept, the focused node's first; a short chain keeps every label."""
    import viser
    from slrs_app.views.tree import TreeView

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        view = TreeView(server, origin=(0.0, 0.0, 1.0))
        view.names = (("red",), ("r0c0", "r0c1"))
        nodes = _chain(n, branch_at)
        focus = nodes[-1].id
        view.set_nodes(nodes, focus=focus)
        shown = view.nodes
        ids = list(view.labels)
        parents = {t.parent for t in shown}
        index = {t.id: k for k, t in enumerate(shown)}
        boxes = [view.label_box(view.positions[index[i]], i not in parents) for i in ids]
        for a in range(len(boxes)):
            for b in range(a):
                p, q = boxes[a], boxes[b]
                assert p[1] <= q[0] or q[1] <= p[0] or p[3] <= q[2] or q[3] <= p[2], (ids[a], ids[b])
        assert focus in ids and 0 in ids
        if n == 3:
            assert len(ids) == len(shown)
        else:
            assert 3 <= len(ids) < len(shown)
    finally:
        server.stop()


def test_slrs_prunes_from_spite_knowledge_are_shown_as_such(front_ws) -> None:
    """sLRS in the paper's regime on shelf_3x6_front (a trial where LRS motion-prunes 45 times): moves SPITE
    already knows have no motion are pruned when generated; the timeline says so, and its tree stays the
    solver's."""
    from slrs.spite.labels import Spite

    ws = front_ws
    problem = random_problem(ws, 3, seed=12)
    solver = Solver(ws, problem, "slrs", math.inf, 12, spite=Spite.build(ws), reachability="grasp",
                    max_expansions=150, strategy="random")  # (needs 47)
    tl = SearchTimeline(ExplainContext.of(problem, "slrs"))
    for ev in solver.events():
        tl.append(ev)
    known = [s for s in tl.steps if isinstance(s.event, ActionFailed) and s.event.known]
    assert known and all(s.kind == StepKind.MOTION_PRUNE for s in known)
    for s in known:
        n = s.event.node
        assert s.sentence.startswith("pruned by SPITE: ") and "no motion validation" in s.sentence
        assert f"{problem.names[n.moved]} {tl.ctx.placements[n.from_p]} -> {tl.ctx.placements[n.to_p]}" in s.sentence
    final = {n.id: n.status for n in tl.nodes_at(len(tl) - 1)}
    assert final == {n.id: n.status for n in solver.tree()}
    assert all(final[s.event.node.id] == SPITE_PRUNED for s in known)


class _NamedBlocker:
    """Stands in for BlockerFinder: names r0c5 as the transit's blocker."""

    def __init__(self, placement: int) -> None:
        self.placement, self.calls = placement, 0

    def transit(self, arr, robot, o) -> int:
        self.calls += 1
        return 1 << self.placement

    def transfer(self, arr, o, to) -> int:
        return 0


def test_solver_learns_a_named_blocker_and_never_retries_while_it_stays(ws) -> None:
    """A's transit "fails" while anything stands on r0c5 (the motion layer is wrapped). The failure is
    reported with its blocker, and A is not tried again from there until r0c5 is empty, although the
    other objects' moves change the occupancy around it; the plan is still re-checked exactly. The
    timeline's sentence for the failure names the blocker."""
    # A deep in the shelf, C and D in the front row; every object moves one column.
    problem = problem_from_names(ws, ["r2c1", "r0c5", "r0c0"], ["r2c2", "r0c4", "r0c1"], names=["A", "C", "D"])
    a_at, c_at = ws.scene.placement("r2c1").index, ws.scene.placement("r0c5").index
    solver = Solver(ws, problem, "lrs", math.inf, strategy="staged", max_expansions=30)  # (needs 9)
    finder = _NamedBlocker(c_at)
    solver.core.memory.blocker_finder = finder  # type: ignore[assignment]
    real, blocked_tries = solver.motion.move, []

    def move(arr, robot, o, to, deadline, prefer=None):
        if o == 0 and arr[0] == a_at and c_at in arr:
            blocked_tries.append(arr)
            return MotionFailure(MotionStage.TRANSIT, "blocked by the test")
        return real(arr, robot, o, to, deadline, prefer)

    solver.motion.move = move  # type: ignore[method-assign]
    events = list(solver.events())
    end = events[-1]
    assert isinstance(end, Solved), end
    assert len(blocked_tries) == 1 and finder.calls == 1
    fails = [e for e in events if isinstance(e, ActionFailed)]
    assert len(fails) == 1 and fails[0].blockers == (1,)
    assert end.stats.learned_blockers == 1 and end.stats.blocker_resets == 0
    assert verify_actions(ws, problem, end.plan.actions) == []
    ctx = ExplainContext.of(problem, "lrs", "staged")
    text = explain(fails[0], ctx)
    assert "in its way: C" in text and "blocked by the test" in text
