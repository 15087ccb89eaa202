"""LRS and sLRS on instances whose answer is known, and the shape of the event stream."""

from __future__ import annotations

import pytest

from slrs.core.errors import SlrsError
from slrs.rearrange.events import (
    ActionValidated,
    CandidatePlan,
    Expanded,
    Failed,
    Perturbation,
    ReachabilityPruned,
    Solved,
    Weighted,
)
from slrs.rearrange.motion import verify_actions
from slrs.rearrange.problem import problem_from_names, random_problem
from slrs.rearrange.solver import NO_PLAN, Solver


@pytest.fixture(scope="module")
def spite(ws):
    from slrs.spite.labels import Spite

    return Spite.build(ws)


def solve(ws, spite, problem, algorithm, **kw):
    solver = Solver(ws, problem, algorithm, spite=spite if algorithm == "slrs" else None, **kw)
    events = list(solver.events())
    return solver, events


@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_monotone_instance_needs_the_blocker_moved_first(ws, spite, algorithm) -> None:
    # A on r1c2 is boxed in by B on r0c2; B must go first. Known answer: [B, A], no perturbation.
    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c0", "r0c5"], names=["A", "B"])
    solver, events = solve(ws, spite, problem, algorithm)
    end = events[-1]
    assert isinstance(end, Solved), end
    assert [a.obj for a in end.plan.actions] == [1, 0]
    assert end.stats.plan_length == 2 and end.stats.perturbations == 0 and end.stats.motion_prunes == 0
    pruned = [e for e in events if isinstance(e, ReachabilityPruned)]
    assert pruned and pruned[0].node.moved == 0 and pruned[0].node.parent == 0
    assert end.stats.reachability_prunes == len(pruned)
    assert verify_actions(ws, problem, end.plan.actions) == []


@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_non_monotone_instance_is_solved_through_a_perturbation(ws, spite, algorithm) -> None:
    # A (r1c2 -> r0c2) waits for B to leave r0c2; B (r0c2 -> r2c2) cannot be placed behind A.
    # Neither can move first, so an object has to visit a buffer: at least 3 actions.
    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c2", "r2c2"], names=["A", "B"])
    solver, events = solve(ws, spite, problem, algorithm, seed=4)
    end = events[-1]
    assert isinstance(end, Solved), end
    perturbs = [e for e in events if isinstance(e, Perturbation) and e.node is not None]
    assert end.stats.perturbations >= len(perturbs) >= 1
    assert end.stats.plan_length >= 3
    assert any(a.to_p not in problem.goal for a in end.plan.actions)  # something visited a buffer
    assert verify_actions(ws, problem, end.plan.actions) == []
    # Deterministic given the seed.
    _, again = solve(ws, spite, problem, algorithm, seed=4)
    assert [(a.obj, a.from_p, a.to_p) for a in again[-1].plan.actions] == \
        [(a.obj, a.from_p, a.to_p) for a in end.plan.actions]


def test_impossible_instance_ends_with_no_plan_within_budget(ws) -> None:
    # Every placement full and every goal taken by another object: no move is ever possible.
    names = [p.name for p in ws.scene.placements]
    problem = problem_from_names(ws, names, names[1:] + names[:1])
    solver = Solver(ws, problem, "lrs", budget_s=1.5, max_perturbations=10**9)
    end = solver.run()
    assert isinstance(end, Failed) and end.reason == NO_PLAN
    assert end.stats.perturbations > 0 and end.stats.reachability_prunes >= 16
    assert end.stats.total_s >= 1.5 and not end.stats.solved


def test_a_tiny_budget_fails_cleanly_and_bad_arguments_are_refused(ws) -> None:
    problem = random_problem(ws, 3, 3)
    end = Solver(ws, problem, "lrs", budget_s=1e-4).run()
    assert isinstance(end, Failed) and end.reason == NO_PLAN and end.stats.algorithm == "lrs"
    with pytest.raises(SlrsError, match="unknown algorithm 'dfs'"):
        Solver(ws, problem, "dfs")
    with pytest.raises(SlrsError, match="budget must be positive"):
        Solver(ws, problem, "lrs", budget_s=0)


@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_event_stream_describes_a_consistent_tree(ws, spite, algorithm) -> None:
    problem = random_problem(ws, 3, 5)
    solver = Solver(ws, problem, algorithm, spite=spite if algorithm == "slrs" else None, seed=5)
    stream = solver.events()
    first = next(stream)  # can be driven one event at a time
    assert isinstance(first, Expanded) and first.node.id == 0 and first.node.parent is None
    events = [first, *stream]
    finals = [e for e in events if isinstance(e, (Solved, Failed))]
    assert finals == [events[-1]] and isinstance(events[-1], Solved)
    seen = {0}
    for e in events:
        node = getattr(e, "node", None)
        if node is None:
            continue
        if node.id not in seen:
            assert node.parent in seen and node.depth >= 1
            seen.add(node.id)
    tree = {n.id: n for n in solver.tree()}
    assert set(tree) == seen
    weights = [e for e in events if isinstance(e, Weighted)]
    if algorithm == "lrs":
        assert all(w.weight == 1.0 and w.path is None for w in weights)
    else:
        assert all(w.weight >= 1.0 and (w.likelihood == 0 or w.weight == pytest.approx(1 / w.likelihood))
                   for w in weights)
    stats = events[-1].stats
    assert stats.expansions == sum(isinstance(e, Expanded) for e in events)
    assert stats.candidates == sum(isinstance(e, CandidatePlan) for e in events)
    assert stats.plan_length == len(events[-1].plan.actions) >= 3
    validated = {e.node.id for e in events if isinstance(e, ActionValidated)}
    assert set(events[-1].plan.node_ids) - validated <= {n.id for n in tree.values() if n.status == "perturbation"}
    assert stats.motion_validations > 0 and stats.roadmap_queries > 0
    assert stats.total_s == pytest.approx(stats.search_s + stats.motion_s, abs=1e-6)


def test_time_between_events_does_not_count_against_the_budget(ws) -> None:
    import time

    problem = problem_from_names(ws, ["r1c2", "r0c2"], ["r0c0", "r0c5"], names=["A", "B"])
    stream = Solver(ws, problem, "lrs", budget_s=1.0).events()
    events = []
    for e in stream:
        events.append(e)
        time.sleep(0.15)  # a user stepping slowly: > 1 s in total
    assert len(events) * 0.15 > 1.0
    assert isinstance(events[-1], Solved) and events[-1].stats.total_s < 1.0
