"""Perturbation strategies, the buffer search, the lower bound and the reachability modes, on known answers."""

from __future__ import annotations

from collections import deque

import pytest

from slrs.core.errors import SlrsError
from slrs.rearrange.constraints import Reachability
from slrs.rearrange.events import Perturbation, Solved
from slrs.rearrange.motion import verify_actions
from slrs.rearrange.problem import problem_from_names, random_problem
from slrs.rearrange.solver import Solver
from slrs.rearrange.taskmodel import TaskModel


@pytest.fixture(scope="module")
def spite(ws):
    from slrs.spite.labels import Spite

    return Spite.build(ws)


def _fresh(spite):
    return type(spite)(spite.ws, spite.vol, spite.build_s, spite.cached)


def _optimum(task: TaskModel, start: tuple[int, ...]) -> int:
    """Fewest actions to the goal under the reachability constraints, by breadth-first search."""
    goal = tuple(task.goal)
    seen, queue = {start: 0}, deque([start])
    while queue:
        arr = queue.popleft()
        if arr == goal:
            return seen[arr]
        for o, to in task.moves(arr):
            nxt = tuple(to if j == o else p for j, p in enumerate(arr))
            if nxt not in seen:
                seen[nxt] = seen[arr] + 1
                queue.append(nxt)
    raise AssertionError("unsolvable")


# A (r1c2 -> r0c2) waits for B to leave r0c2; B (r0c2 -> r2c2) cannot be placed behind A: one object
# has to visit a buffer, so the best plan has exactly 3 actions.
NON_MONOTONE = (["r1c2", "r0c2"], ["r0c2", "r2c2"])


@pytest.mark.parametrize("algorithm,strategy", [("lrs", "buffers"), ("slrs", "buffers"), ("lrs", "spite"),
                                                ("slrs", "spite")])
def test_informed_strategies_solve_a_non_monotone_instance(ws, spite, algorithm, strategy) -> None:
    problem = problem_from_names(ws, *NON_MONOTONE, names=["A", "B"])
    solver = Solver(ws, problem, algorithm, spite=_fresh(spite), strategy=strategy, seed=1)
    events = list(solver.events())
    end = events[-1]
    assert isinstance(end, Solved), end
    s = end.stats
    assert s.lower_bound == 3 and s.objects_to_move == 2 and s.strategy == strategy
    assert s.plan_length >= s.lower_bound and s.buffer_moves >= 1
    if strategy == "buffers":  # best-first with an admissible bound finds the 3-action plan here
        assert s.plan_length == 3 and s.perturbations == 0
        assert not any(isinstance(e, Perturbation) for e in events)
    else:
        assert any(isinstance(e, Perturbation) and e.node is not None for e in events)
    assert verify_actions(ws, problem, end.plan.actions) == []


def test_lower_bound_never_exceeds_the_optimum(ws) -> None:
    for seed in range(6):
        problem = random_problem(ws, 3, 40 + seed)
        for mode in ("approach", "grasp"):
            task = TaskModel(Reachability(ws.grasps, problem.goal, problem.shapes, mode=mode))
            start = tuple(problem.start)
            assert 3 <= task.lower_bound(start) <= _optimum(task, start)


def test_buffer_search_plans_respect_the_bound_and_are_rechecked(ws) -> None:
    problem = random_problem(ws, 6, 7)
    end = Solver(ws, problem, "lrs", strategy="buffers", budget_s=120).run()
    assert isinstance(end, Solved), end
    assert end.stats.plan_length >= end.stats.lower_bound >= 6
    assert verify_actions(ws, problem, end.plan.actions) == []


def test_grasp_mode_lets_through_what_only_the_approach_blocks(ws, spite) -> None:
    g = ws.grasps
    # Somewhere the approach is blocked but the grasp configuration is not: grasp mode frees it.
    gi, p, _ = (int(x[0]) for x in (g.pick_blockers & ~g.pick_blockers_grasp).nonzero())
    at = int(g.placement[gi])
    approach, grasp = Reachability(g, (0,), mode="approach"), Reachability(g, (0,), mode="grasp")
    assert gi not in approach.free_grasps(at, [p]) and gi in grasp.free_grasps(at, [p])
    problem = random_problem(ws, 3, 2)
    end = Solver(ws, problem, "slrs", spite=_fresh(spite), reachability="grasp", seed=2).run()
    assert isinstance(end, Solved) and end.stats.reachability == "grasp"
    assert verify_actions(ws, problem, end.plan.actions) == []
    with pytest.raises(SlrsError, match="unknown reachability mode 'side'"):
        Solver(ws, problem, "lrs", reachability="side")
    with pytest.raises(SlrsError, match="unknown strategy 'greedy'"):
        Solver(ws, problem, "lrs", strategy="greedy")
    with pytest.raises(SlrsError, match="'spite' strategy needs a SPITE"):
        Solver(ws, problem, "lrs", strategy="spite")


def test_buffer_search_learns_a_failed_move_and_finds_another_way(ws) -> None:
    """A move whose motions fail is pruned with its subtree, never tried again among as many objects,
    and the arrangements below it stay reachable by other moves."""
    from slrs.rearrange.motion import MotionFailure, MotionStage

    problem = problem_from_names(ws, *NON_MONOTONE, names=["A", "B"])
    first = Solver(ws, problem, "lrs", strategy="buffers").run()
    assert isinstance(first, Solved)
    a = first.plan.actions[0]
    banned = (a.obj, a.from_p, a.to_p)
    solver = Solver(ws, problem, "lrs", strategy="buffers")
    real, tried = solver.motion.move, []

    def move(arr, robot, o, to, deadline, prefer=None):
        tried.append((o, arr[o], to))
        if (o, arr[o], to) == banned:
            return MotionFailure(MotionStage.TRANSFER, "banned by the test")
        return real(arr, robot, o, to, deadline, prefer)

    solver.motion.move = move
    end = solver.run()
    assert isinstance(end, Solved), end
    assert tried.count(banned) == 1 and end.stats.motion_prunes == 1
    assert banned not in [(x.obj, x.from_p, x.to_p) for x in end.plan.actions]
    assert end.stats.plan_length >= first.stats.plan_length
    assert verify_actions(ws, problem, end.plan.actions) == []
