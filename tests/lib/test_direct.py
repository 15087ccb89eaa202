"""Straight-to-goal task plans, their local search and plan repair, on instances whose answers are known."""

from __future__ import annotations

from collections import deque

from slrs.rearrange.constraints import Reachability
from slrs.rearrange.direct import DirectPlanner
from slrs.rearrange.problem import problem_from_names
from slrs.rearrange.repair import repair
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.taskplans import apply, possible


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


def _replay(reach: Reachability, start: tuple[int, ...], moves: list[tuple[int, int]]) -> tuple[int, ...]:
    """Play moves with the table-based checks (not the bitmask model the planners use); fail on a blocked one."""
    arr = tuple(start)
    for o, to in moves:
        assert to not in arr and reach.movable(o, arr, to), (o, arr[o], to)
        arr = tuple(to if j == o else p for j, p in enumerate(arr))
    return arr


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
    assert _optimum(task, start) == 3
    planner = DirectPlanner(task)
    for moves in (planner.plan(start), planner.improve(start)):
        assert moves is not None and len(moves) == 3 and _buffer_moves(task, moves) == 1
        assert all(o != 2 for o, _ in moves)
        assert _replay(reach, start, moves) == tuple(task.goal)


def test_a_deep_goal_behind_a_filled_one_is_taken_first(ws) -> None:
    """A (r1c2 -> r0c2) waits for B to leave r0c2, and B (r0c2 -> r2c2) cannot be placed behind A once A
    is at its goal: settling A first would leave B no place grasp, so the planner does not, and the plan
    is the optimum, 3 actions with one buffer move."""
    reach, task, start = _task(ws, ["r1c2", "r0c2"], ["r0c2", "r2c2"])
    moves = DirectPlanner(task).plan(start)
    assert moves is not None and len(moves) == _optimum(task, start) == 3 and _buffer_moves(task, moves) == 1
    assert _replay(reach, start, moves) == tuple(task.goal)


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
        assert _replay(reach, start, better) == tuple(task.goal)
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
    assert _replay(reach, start, mended) == tuple(task.goal)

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
    assert apply(start, mended) == tuple(task.goal) and _replay(reach, start, mended) == tuple(task.goal)
