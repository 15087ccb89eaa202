"""Straight-to-goal task plans, their local search, plan edits and plan repair, on instances whose answers
are known; the shortening pass on a solver's plan."""

from __future__ import annotations

import json
import math

import pytest

from slrs.rearrange.constraints import Reachability
from slrs.rearrange.direct import DirectPlanner
from slrs.rearrange.events import Solved
from slrs.rearrange.planedits import tidy
from slrs.rearrange.problem import problem_from_names
from slrs.rearrange.repair import repair
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.taskplans import apply, possible, shorten
from tests.tasks import bfs_optimum, replay


def _task(ws, start: list[str], goal: list[str]) -> tuple[Reachability, TaskModel, tuple[int, ...]]:
    problem = problem_from_names(ws, start, goal)
    reach = Reachability(ws.grasps, problem.goal, problem.shapes)
    return reach, TaskModel(reach), tuple(problem.start)


def _buffer_moves(task: TaskModel, moves: list[tuple[int, int]]) -> int:
    return sum(to != task.goal[o] for o, to in moves)


def test_a_swap_needs_exactly_one_buffer_move(ws) -> None:
    """Two front objects exchange places: neither goal is free, so one of them visits a buffer; the
    best plan has 3 actions (breadth-first search agrees) and the planner finds it, greedy or improved.
    A third object already at its goal stays where it is."""
    reach, task, start = _task(ws, ["r0c1", "r0c3", "r0c5"], ["r0c3", "r0c1", "r0c5"])
    assert bfs_optimum(task, start) == 3
    planner = DirectPlanner(task)
    for moves in (planner.plan(start), planner.improve(start)):
        assert moves is not None and len(moves) == 3 and _buffer_moves(task, moves) == 1
        assert all(o != 2 for o, _ in moves)
        assert replay(reach, start, moves) == tuple(task.goal)


def test_a_deep_goal_behind_a_filled_one_is_taken_first(ws) -> None:
    """A (r1c2 -> r0c2) waits for B to leave r0c2, and B (r0c2 -> r2c2) cannot be placed behind A once A
    is at its goal: settling A first would leave B no place grasp, so the planner does not, and the plan
    is the optimum, 3 actions with one buffer move."""
    reach, task, start = _task(ws, ["r1c2", "r0c2"], ["r0c2", "r2c2"])
    moves = DirectPlanner(task).plan(start)
    assert moves is not None and len(moves) == bfs_optimum(task, start) == 3 and _buffer_moves(task, moves) == 1
    assert replay(reach, start, moves) == tuple(task.goal)


def test_a_placement_a_later_move_needs_empty_is_not_settled_first(ws) -> None:
    """A (r0c1 -> r0c3) and B (r0c5 -> r0c0) are free to go in either order, and the planner moves A first.
    Once B's pick has been learned to need r0c3 empty (a failed motion named what stood there), settling A at
    r0c3 first would leave B unpickable for good: the planner moves B first, greedy or improved, and at B's
    move r0c3 is empty."""
    reach, task, start = _task(ws, ["r0c1", "r0c5"], ["r0c3", "r0c0"])
    assert DirectPlanner(task).plan(start) == [(0, task.goal[0]), (1, task.goal[1])]
    g_a = task.goal[0]

    def clear(o: int, frm: int, to: int) -> int:
        return 1 << g_a if o == 1 and frm >= 0 and to == -1 else 0  # B's pick, from where it stands

    planner = DirectPlanner(task, clear=clear)
    for moves in (planner.plan(start), planner.improve(start)):
        assert moves is not None and len(moves) == 2 and replay(reach, start, moves) == tuple(task.goal)
        k = next(i for i, (o, _) in enumerate(moves) if o == 1)
        assert g_a not in apply(start, moves[:k])


def test_the_local_search_never_lengthens_a_plan_and_is_bounded_by_counts(ws) -> None:
    """Dense 9-object shelf instances: the improved plan is never longer than the greedy one, replays
    under the tables and is at least the lower bound; the search makes at most 1 + `rollouts` plans, and
    on some instance it finds a shorter plan."""
    from slrs.bench.suite import INSTANCES_DIR, load_instances

    shorter = 0
    for inst in load_instances(INSTANCES_DIR / "shelf_3x6_09objects.json")["instances"][:6]:
        reach, task, start = _task(ws, inst["start"], inst["goal"])
        planner = DirectPlanner(task)
        greedy = planner.plan(start)
        if greedy is None:
            continue
        before = planner.plans
        better = planner.improve(start, rollouts=20)
        assert better is not None and task.lower_bound(start) <= len(better) <= len(greedy)
        assert planner.plans - before <= 21
        assert replay(reach, start, better) == tuple(task.goal)
        shorter += len(better) < len(greedy)
    assert shorter > 0


def test_repair_moves_a_failed_buffer_move_elsewhere(ws) -> None:
    """B's move to the buffer r0c0 failed (learned: refused): the repaired plan parks B elsewhere, keeps
    the rest and stays 3 actions long and possible; with every buffer refused it does not exist."""
    names = [p.name for p in ws.scene.placements]
    reach, task, start = _task(ws, ["r1c2", "r0c2"], ["r0c2", "r2c2"])
    x = names.index("r0c0")
    plan = [(1, x), (0, task.goal[0]), (1, task.goal[1])]
    assert possible(task, start, plan)

    def not_there(o: int, frm: int, to: int, occ: int) -> bool:
        return (o, to) != (1, x)

    mended = repair(task, start, plan, not_there)
    assert mended is not None and len(mended) == 3 and mended[1:] == plan[1:]
    assert mended[0][0] == 1 and mended[0][1] not in (x, task.goal[1])
    assert possible(task, start, mended, not_there)
    assert replay(reach, start, mended) == tuple(task.goal)

    def no_buffer(o: int, frm: int, to: int, occ: int) -> bool:
        return o != 1 or to == task.goal[1]

    assert repair(task, start, plan, no_buffer) is None


def test_repair_makes_a_blocked_move_later(ws) -> None:
    """A's move failed while C stood at r0c4 (learned: A may not leave until r0c4 is empty); C moves next
    in the plan, so the repaired plan makes A's move right after C's, as long as before."""
    names = [p.name for p in ws.scene.placements]
    reach, task, start = _task(ws, ["r0c1", "r0c4", "r0c5"], ["r0c2", "r0c3", "r0c5"])
    plan = [(0, task.goal[0]), (1, task.goal[1])]
    c = names.index("r0c4")

    def after_c(o: int, frm: int, to: int, occ: int) -> bool:
        return o != 0 or not (occ >> c) & 1

    assert not possible(task, start, plan, after_c)
    mended = repair(task, start, plan, after_c)
    assert mended == [plan[1], plan[0]]
    assert apply(start, mended) == tuple(task.goal) and replay(reach, start, mended) == tuple(task.goal)


def test_tidy_makes_a_needless_buffer_visit_a_later_move(ws) -> None:
    """A (r0c0 -> r0c2) was parked at r0c5 while C left r0c2 for r0c4: merging A's two moves into the
    first (taskplans.shorten) is not possible, r0c2 is still taken then; making A wait is, and the plan
    is then the optimum, 2 actions. Tidying never lengthens a plan and leaves a tidy one alone."""
    names = [p.name for p in ws.scene.placements]
    reach, task, start = _task(ws, ["r0c0", "r0c2"], ["r0c2", "r0c4"])
    plan = [(0, names.index("r0c5")), (1, task.goal[1]), (0, task.goal[0])]
    assert possible(task, start, plan) and shorten(task, start, plan) == plan
    tidied, checks = tidy(task, start, plan)
    assert tidied == [(1, task.goal[1]), (0, task.goal[0])] and len(tidied) == bfs_optimum(task, start) and checks >= 1
    assert replay(reach, start, tidied) == tuple(task.goal)
    assert tidy(task, start, tidied)[0] == tidied


@pytest.mark.slow
def test_the_shortening_pass_never_lengthens_a_plan_and_every_move_passes_the_plan_checker(ws) -> None:
    """9-object suite instance 1 (LRS, counted work): the first validated plan is shortened by the pass;
    the plan it returns is shorter, every action's motions pass the exact re-check and the plan file
    passes check_plan (the checker `slrs check` runs)."""
    from slrs.bench.suite import INSTANCES_DIR, load_instances
    from slrs.model.plan_format import parse_plan
    from slrs.rearrange.motion import verify_actions
    from slrs.rearrange.plan_file import plan_to_dict
    from slrs.rearrange.solver import Solver
    from slrs.validity.plan_check import check_plan

    inst = load_instances(INSTANCES_DIR / "shelf_3x6_09objects.json")["instances"][1]
    problem = problem_from_names(ws, inst["start"], inst["goal"])
    end = Solver(ws, problem, "lrs", math.inf, strategy="staged", max_expansions=20_000,
                 postprocess=False).run()  # (needs 7,986)
    assert isinstance(end, Solved), end
    s = end.stats
    assert s.lower_bound <= s.plan_length < s.first_plan_length and s.shortened == s.first_plan_length - s.plan_length
    assert verify_actions(ws, problem, end.plan.actions) == []
    assert check_plan(parse_plan(json.loads(json.dumps(plan_to_dict(ws, end.plan, end.stats))))) == []
