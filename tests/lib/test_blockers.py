"""Blockers of failed motions: named, learned as "clear these first", and planned around."""

from __future__ import annotations

import pytest

from slrs.rearrange.constraints import Reachability
from slrs.rearrange.motion import LazyRoadmap, MotionFailure, MotionLayer, MotionStage, verify_actions
from slrs.rearrange.problem import problem_from_names
from slrs.rearrange.staged import StagedPlanner, possible
from slrs.rearrange.taskmodel import TaskModel
from slrs.roadmap.lazy import EdgeValidator

# A deep in the shelf, C and D in the front row; every object moves one column.
THREE = (["r2c1", "r0c5", "r0c0"], ["r2c2", "r0c4", "r0c1"])


def _placement(ws, name: str) -> int:
    return next(p.index for p in ws.scene.placements if p.name == name)


def test_staged_planner_clears_the_learned_blockers_before_the_move(ws) -> None:
    """Told that A may not leave its placement while r0c5 is occupied, the planner moves C (on r0c5)
    out first; without that, A's deep goal is filled first (so the test sees the difference)."""
    problem = problem_from_names(ws, *THREE, names=["A", "C", "D"])
    task = TaskModel(Reachability(ws.grasps, problem.goal, problem.shapes))
    start, a_at, c_at = tuple(problem.start), _placement(ws, "r2c1"), _placement(ws, "r0c5")

    free = StagedPlanner(task).plan(start)
    assert free is not None and free[0][0] == 0  # A first

    def clear(o: int, frm: int, to: int) -> int:
        return 1 << c_at if (o, frm) == (0, a_at) else 0

    def allowed(o: int, frm: int, to: int, occ: int) -> bool:
        return not clear(o, frm, to) & occ

    moves = StagedPlanner(task, allowed=allowed, clear=clear).plan(start)
    assert moves is not None and possible(task, start, moves, allowed)
    first_a = next(i for i, (o, _) in enumerate(moves) if o == 0)
    assert any(o == 1 for o, _ in moves[:first_a])  # C has left r0c5 before A moves


def test_named_blockers_are_enough_to_clear_the_way(ws) -> None:
    """On a dense shelf, for every object that has a free pick grasp: without the objects named as its
    transit's blockers (the rest left standing), an exact lazy roadmap search (uncapped) finds a transit
    from home, so clearing them is enough; with none named there is one among all the objects. (On these
    start arrangements no transit from home is blocked; the wide shelf's blocked transits come mid-plan.)"""
    from slrs.bench.suite import INSTANCES_DIR, load_instances
    from slrs.spite.labels import Spite

    inst = load_instances(INSTANCES_DIR / "shelf_3x6_12objects.json")["instances"][0]
    problem = problem_from_names(ws, inst["start"], inst["goal"])
    _check_transits(ws, problem, Spite.build(ws), int(ws.roadmap.home_node))


def _check_transits(ws, problem, spite, home: int) -> None:
    """The test above on one start arrangement (it asserts for each object)."""
    from slrs.rearrange.blockers import BlockerFinder

    reach = Reachability(ws.grasps, problem.goal, problem.shapes)
    finder = BlockerFinder(ws, problem, reach, spite, EdgeValidator(ws))
    arr = tuple(problem.start)
    for o in range(problem.n):
        if not len(reach.object_grasps(o, arr[o], arr)):
            continue
        found = finder.transit(arr, home, o)
        assert found & ~reach_occupancy(arr, o) == 0  # only placements of other objects
        keep = [j for j in range(problem.n) if j == o or not (found >> arr[j]) & 1]
        sub, sub_reach, layer = _exact_layer(ws, [ws.scene.placements[arr[j]].name for j in keep],
                                             [ws.scene.placements[problem.goal[j]].name for j in keep])
        sub_arr, so = tuple(sub.start), keep.index(o)
        picks = sub_reach.object_grasps(so, sub_arr[so], sub_arr)
        assert any(layer.transit(home, sub_arr, int(g), float("inf")) is not None for g in picks), o


def reach_occupancy(arr: tuple[int, ...], o: int) -> int:
    return sum(1 << p for j, p in enumerate(arr) if j != o)


def _exact_layer(ws, start: list[str], goal: list[str]):
    """(problem, reachability, motion layer) for these placements, the layer's roadmap search uncapped: it
    fails only where no roadmap path is free."""
    sub = problem_from_names(ws, start, goal)
    reach = Reachability(ws.grasps, sub.goal, sub.shapes)
    lazy = LazyRoadmap(ws, EdgeValidator(ws), max_searches=None, problem=sub)
    return sub, reach, MotionLayer(ws, sub, reach, lazy, EdgeValidator(ws))


# Found by running the staged sLRS on shelf_3x6-09-02 (benchmarks/instances): carrying object 3 (on r1c1, or on
# r0c4) deep into r2c3 fails; the finder names the front-row objects in its way.
REAL_TRANSFERS = [
    (["r0c0", "r0c2", "r0c5", "r1c1", "r1c0", "r1c5", "r2c4", "r2c2", "r0c3"], 3, "r2c3", {"r0c3"}),
    (["r0c0", "r0c2", "r0c5", "r0c4", "r1c0", "r1c5", "r2c4", "r2c2", "r0c3"], 3, "r2c3", {"r0c3", "r0c5"}),
]


@pytest.mark.slow
@pytest.mark.parametrize("names, o, to, named", REAL_TRANSFERS)
def test_a_real_blocked_transfer_names_its_blockers_and_clearing_them_frees_it(ws, names, o, to, named) -> None:
    """Real geometry, no stubs: an exact, uncapped motion search finds no transfer among all the objects; the
    blocker finder names the expected placements; and without the objects standing there (the rest left in
    place) the same uncapped search finds every motion of the move."""
    from slrs.rearrange.blockers import BlockerFinder
    from slrs.spite.labels import Spite

    def layer_for(keep: list[int]):  # the move's own end is the goal: o at `to`
        return _exact_layer(ws, [names[j] for j in keep], [to if j == o else names[j] for j in keep])

    everyone = list(range(len(names)))
    problem, reach, layer = layer_for(everyone)
    arr, target, home = tuple(problem.start), _placement(ws, to), int(ws.roadmap.home_node)
    res = layer.move(arr, home, o, target, float("inf"))
    assert isinstance(res, MotionFailure) and res.stage == MotionStage.TRANSFER, res
    finder = BlockerFinder(ws, problem, reach, Spite.build(ws), EdgeValidator(ws))
    found = finder.transfer(arr, o, target)
    assert {p.name for p in ws.scene.placements if (found >> p.index) & 1} == named
    keep = [j for j in everyone if names[j] not in named]
    sub, _, sub_layer = layer_for(keep)
    freed = sub_layer.move(tuple(sub.start), home, keep.index(o), target, float("inf"))
    assert not isinstance(freed, MotionFailure), freed
    assert verify_actions(ws, sub, [freed]) == []  # and the motions found are free in continuous time
