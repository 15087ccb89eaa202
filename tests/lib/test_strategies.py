"""Perturbation strategies, the buffer search, the lower bound and the reachability modes, on known answers."""

from __future__ import annotations

import math

import pytest

from slrs.core.errors import SlrsError
from slrs.rearrange.constraints import Reachability
from slrs.rearrange.events import Perturbation, Solved
from slrs.rearrange.motion import verify_actions
from slrs.rearrange.problem import problem_from_names, random_problem
from slrs.rearrange.solver import Solver
from slrs.rearrange.taskmodel import TaskModel
from tests.tasks import bfs_optimum, replay

# A (r1c2 -> r0c2) waits for B to leave r0c2; B (r0c2 -> r2c2) cannot be placed behind A: one object
# has to visit a buffer, so the best plan has exactly 3 actions.
NON_MONOTONE = (["r1c2", "r0c2"], ["r0c2", "r2c2"])


@pytest.mark.parametrize("algorithm,strategy", [("lrs", "buffers"), ("slrs", "buffers"), ("lrs", "spite"),
                                                ("slrs", "spite"), ("lrs", "staged"), ("slrs", "staged")])
def test_informed_strategies_solve_a_non_monotone_instance(ws, fresh_spite, algorithm, strategy) -> None:
    problem = problem_from_names(ws, *NON_MONOTONE, names=["A", "B"])
    # Work bounds, not seconds, in this file's solver runs: outcomes do not depend on the machine's load.
    solver = Solver(ws, problem, algorithm, math.inf, 1, fresh_spite(), strategy=strategy,
                    max_expansions=30)  # (needs 6)
    events = list(solver.events())
    end = events[-1]
    assert isinstance(end, Solved), end
    s = end.stats
    assert s.lower_bound == 3 and s.objects_to_move == 2 and s.strategy == strategy
    assert s.plan_length >= s.lower_bound and s.buffer_moves >= 1
    if strategy in ("buffers", "staged"):  # both find the 3-action plan here (staged: B's deep goal first)
        assert s.plan_length == 3 and s.perturbations == 0
        assert not any(isinstance(e, Perturbation) for e in events)
    else:
        assert any(isinstance(e, Perturbation) and e.node is not None for e in events)
    assert verify_actions(ws, problem, end.plan.actions) == []


def test_lower_bound_never_exceeds_thebfs_optimum(ws) -> None:
    for seed in range(6):
        problem = random_problem(ws, 3, 40 + seed)
        for mode in ("approach", "grasp"):
            task = TaskModel(Reachability(ws.grasps, problem.goal, problem.shapes, mode=mode))
            start = tuple(problem.start)
            assert 3 <= task.lower_bound(start) <= bfs_optimum(task, start)


def _reference_bound(task: TaskModel, arr: tuple[int, ...]) -> int:
    """The lower bound as the taskmodel module doc defines it, computed plainly (sets, every pair, networkx's
    strongly connected components) for comparison with the bitmask version the searches call."""
    import networkx as nx

    goal = task.goal
    mis = [i for i in range(task.n) if arr[i] != goal[i]]
    if not mis:
        return 0

    def alone(a: int) -> set[int]:  # placements that by themselves block every pick grasp of a or place grasp
        m = task.alone_pick[arr[a]] | task.alone_place[goal[a]]
        return {p for p in range(task.P) if (m >> p) & 1}

    g = nx.DiGraph()
    g.add_nodes_from(mis)
    for a in mis:
        for b in mis:
            if b != a and (arr[b] == goal[a] or arr[b] in alone(a)):
                g.add_edge(b, a)  # b must move before a
            if b != a and goal[b] in alone(a):
                g.add_edge(a, b)  # a must move before b
    alive = list(mis)
    pairs = 0
    for v in mis:
        if v not in alive:
            continue
        for u in sorted(g.successors(v), key=mis.index):
            if u in alive and u != v and g.has_edge(u, v):
                alive = [x for x in alive if x not in (u, v)]
                pairs += 1
                break
    rest = g.subgraph(alive)
    cycles = sum(1 for c in nx.strongly_connected_components(rest)
                 if len(c) > 1 or any(rest.has_edge(v, v) for v in c))
    extra = 2 * sum(1 for j in range(task.n) if arr[j] == goal[j] and any(arr[j] in alone(a) for a in mis))
    return len(mis) + pairs + cycles + extra


@pytest.mark.parametrize("objects", [9, 12])
def test_lower_bound_matches_its_definition_on_dense_arrangements(ws, objects) -> None:
    """The bitmask lower bound against a plain computation of the same definition, on arrangements a random
    walk of allowed moves meets (cycles in the precedence graph, objects at their goal in the way)."""
    import random

    rng, above = random.Random(objects), 0
    for seed in range(4):
        problem = random_problem(ws, objects, seed)
        task = TaskModel(Reachability(ws.grasps, problem.goal, problem.shapes))
        arr = tuple(problem.start)
        for _ in range(150):
            bound = task.lower_bound(arr)
            assert bound == _reference_bound(task, arr), arr
            mis = sum(p != q for p, q in zip(arr, problem.goal))
            above += bound > mis
            moves = task.moves(arr)
            if not moves:
                break
            o, to = moves[rng.randrange(len(moves))]
            arr = tuple(to if j == o else p for j, p in enumerate(arr))
    assert above > 0  # the walk met arrangements where the bound counts more than the objects off their goal


def test_buffer_search_plans_respect_the_bound_and_are_rechecked(ws) -> None:
    problem = random_problem(ws, 6, 7)
    end = Solver(ws, problem, "lrs", math.inf, strategy="buffers", max_expansions=150).run()  # (needs 45)
    assert isinstance(end, Solved), end
    assert end.stats.plan_length >= end.stats.lower_bound >= 6
    assert verify_actions(ws, problem, end.plan.actions) == []


def test_grasp_mode_lets_through_what_only_the_approach_blocks(ws, fresh_spite) -> None:
    g = ws.grasps
    # Somewhere the approach is blocked but the grasp configuration is not: grasp mode frees it.
    gi, p, _ = (int(x[0]) for x in (g.pick_blockers & ~g.pick_blockers_grasp).nonzero())
    at = int(g.placement[gi])
    approach, grasp = Reachability(g, (0,), mode="approach"), Reachability(g, (0,), mode="grasp")
    assert gi not in approach.free_grasps(at, [p]) and gi in grasp.free_grasps(at, [p])
    problem = random_problem(ws, 3, 2)
    end = Solver(ws, problem, "slrs", math.inf, 2, fresh_spite(), reachability="grasp", max_expansions=30,
                 strategy="random").run()
    assert isinstance(end, Solved) and end.stats.reachability == "grasp"
    assert verify_actions(ws, problem, end.plan.actions) == []
    with pytest.raises(SlrsError, match="unknown reachability mode 'side'"):
        Solver(ws, problem, "lrs", reachability="side", strategy="random")
    with pytest.raises(SlrsError, match="unknown strategy 'greedy'"):
        Solver(ws, problem, "lrs", strategy="greedy")
    with pytest.raises(SlrsError, match="'spite' strategy needs a SPITE"):
        Solver(ws, problem, "lrs", strategy="spite")


@pytest.mark.parametrize("strategy", ["buffers", "staged"])
def test_buffer_search_learns_a_failed_move_and_finds_another_way(ws, strategy) -> None:
    """A move whose motions fail is pruned with its subtree, never tried again among as many objects,
    and the arrangements below it stay reachable by other moves (staged: planned again around it)."""
    from slrs.rearrange.motion import MotionFailure, MotionStage

    problem = problem_from_names(ws, *NON_MONOTONE, names=["A", "B"])
    first = Solver(ws, problem, "lrs", math.inf, strategy=strategy, max_expansions=30).run()  # (needs 6)
    assert isinstance(first, Solved)
    a = first.plan.actions[0]
    banned = (a.obj, a.from_p, a.to_p)
    solver = Solver(ws, problem, "lrs", math.inf, strategy=strategy, max_expansions=30)  # (needs 9)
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


def _suite_problem(ws, name: str, index: int):
    from slrs.bench.suite import INSTANCES_DIR, load_instances

    inst = load_instances(INSTANCES_DIR / name)["instances"][index]
    return problem_from_names(ws, inst["start"], inst["goal"])



def test_staged_planner_solves_a_dense_shelf_and_proves_a_frozen_one_impossible(ws) -> None:
    """12 objects among 16 placements: the best-first search finds nothing here in seconds; the
    goal-by-goal planner's plan must replay move by move under the reachability tables. Instance 13
    has every free placement behind full rows: nothing can move at all, so no plan exists."""
    from slrs.rearrange.staged import StagedPlanner, occupancy_reachable

    problem = _suite_problem(ws, "shelf_3x6_12objects.json", 0)
    reach = Reachability(ws.grasps, problem.goal, problem.shapes)
    task = TaskModel(reach)
    moves = StagedPlanner(task).plan(tuple(problem.start))
    assert moves is not None
    assert replay(reach, tuple(problem.start), moves) == tuple(problem.goal)
    assert len(moves) >= task.lower_bound(tuple(problem.start))
    assert occupancy_reachable(task, tuple(problem.start), tuple(problem.goal)) is True

    frozen = _suite_problem(ws, "shelf_3x6_12objects.json", 13)
    reach = Reachability(ws.grasps, frozen.goal, frozen.shapes)
    start = tuple(frozen.start)
    free = [b for b in range(len(ws.scene.placements)) if b not in start and len(ws.grasps.of_placement(b))]
    assert not any(reach.movable(o, start, b) for o in range(frozen.n) for b in free)  # independently: stuck
    task = TaskModel(reach)
    assert occupancy_reachable(task, start, tuple(frozen.goal)) is False
    assert StagedPlanner(task).plan(start) is None
    from slrs.bench.suite import INSTANCES_DIR, load_instances  # the suite file says so too

    flags = [i["provably_impossible"] for i in load_instances(INSTANCES_DIR / "shelf_3x6_12objects.json")["instances"]]
    assert flags[13] == {"approach": True, "grasp": True} and flags[0] == {"approach": False, "grasp": False}


def test_stage_search_fast_filters_agree_with_their_definitions(ws) -> None:
    """The stage A*'s per-expansion successor filter gives, for every lifted object, exactly the targets
    TaskModel.can_place allows among the others (on arrangements from random walks of a 12-object shelf);
    and a planner told the refused targets as a mask (`forbidden`) plans exactly as one asking `allowed` per
    target, with the same expansions, under a rule that refuses one move in seven."""
    import random

    from slrs.rearrange.staged import StagedPlanner

    problem = _suite_problem(ws, "shelf_3x6_12objects.json", 0)
    task = TaskModel(Reachability(ws.grasps, problem.goal, problem.shapes))
    planner = StagedPlanner(task)
    rng, arr, checked = random.Random(3), tuple(problem.start), 0
    for _ in range(300):
        occ = task.occupancy(arr)
        free, freed_by = planner._placeable(occ)
        for s in arr:
            others = occ & ~(1 << s)
            fast = (free | freed_by.get(s, 0)) & ~others
            slow = sum(1 << q for q in range(task.P) if task.can_place(q, others))
            assert fast & ~(1 << s) == slow & ~(1 << s), (arr, s)
            checked += 1
        moves = task.moves(arr)
        assert moves  # (this instance can always move something)
        o, to = rng.choice(moves)
        arr = tuple(to if j == o else p for j, p in enumerate(arr))
    assert checked == 300 * problem.n

    def allowed(o: int, frm: int, to: int, occ: int) -> bool:
        return (o * 7 + frm * 5 + to * 3 + occ.bit_count()) % 7 != 0

    refused = []

    def forbidden(o: int, frm: int, occ: int, targets: int) -> int:
        out = sum(1 << to for to in range(task.P) if (targets >> to) & 1 and not allowed(o, frm, to, occ))
        refused.append(out.bit_count())
        return out

    start = tuple(problem.start)
    per_target, masked = StagedPlanner(task, allowed=allowed), StagedPlanner(task, allowed=allowed, forbidden=forbidden)
    plan = per_target.plan(start)
    assert plan is not None and masked.plan(start) == plan
    assert masked.expansions == per_target.expansions > 0 and sum(refused) > 0


@pytest.mark.slow
def test_staged_solver_plans_are_rechecked_on_a_dense_shelf(ws, fresh_spite) -> None:
    from slrs.rearrange.events import CandidatePlan, FailureKind

    problem = _suite_problem(ws, "shelf_3x6_09objects.json", 2)
    events = list(Solver(ws, problem, "slrs", math.inf, spite=fresh_spite(), strategy="staged",
                         max_expansions=110_000).events())  # (needs 36,118)
    end = events[-1]
    assert isinstance(end, Solved), end
    s = end.stats
    assert s.plan_length >= s.lower_bound >= 9
    assert verify_actions(ws, problem, end.plan.actions) == []
    # the shortening pass: the first validated plan (25 actions) is shortcut and re-validated
    shorter = [e for e in events if isinstance(e, CandidatePlan) and e.replaces is not None]
    assert shorter and s.shortened > 0 and s.plan_length == s.first_plan_length - s.shortened
    assert all(len(e.nodes) - 1 < e.replaces for e in shorter)
    assert s.task_optimum == 0 or s.plan_length >= s.task_optimum  # 0: moves learned to fail, none proven
    frozen = _suite_problem(ws, "shelf_3x6_12objects.json", 13)
    fail = Solver(ws, frozen, "lrs", math.inf, strategy="staged", max_expansions=40).run()  # (gives up after 12)
    assert not isinstance(fail, Solved) and fail.kind == FailureKind.EXHAUSTED
    assert fail.reason.startswith("no plan exists") and "cannot be reached" in fail.reason


@pytest.mark.slow
def test_staged_solver_ends_with_the_task_optimum_when_no_move_fails(ws) -> None:
    """9-object suite instance 6: the first plan has 15 actions, the optimum under the tables is 13 (also
    found by a separate A* run over the same tables); every move of it has motions, so the shortening
    pass ends with a 13-action plan and reports it as the proven optimum."""
    problem = _suite_problem(ws, "shelf_3x6_09objects.json", 6)
    end = Solver(ws, problem, "lrs", math.inf, strategy="staged", max_expansions=4000).run()  # (needs 1,289)
    assert isinstance(end, Solved), end
    s = end.stats
    assert s.motion_prunes == 0 and s.first_plan_length > 13
    assert s.plan_length == s.task_optimum == 13
    assert verify_actions(ws, problem, end.plan.actions) == []


@pytest.mark.slow
def test_the_shortening_pass_stops_after_its_limit_of_failed_candidates(ws, monkeypatch) -> None:
    """9-object suite instance 6 (first plan 15 actions, a 13-action one shorter): with every shorter candidate
    made to fail its validation (and nothing learned from it, so the same one comes back), the pass tries
    exactly SHORTEN_FAILS of them and keeps the validated plan."""
    import slrs.rearrange.shortening as shortening

    real = shortening.validate
    tried: list[int] = []

    def failing(core, cand, candidate, replaces=None):
        if replaces is None:
            return (yield from real(core, cand, candidate))
        tried.append(replaces)
        return False

    monkeypatch.setattr(shortening, "SHORTEN_FAILS", 3)
    monkeypatch.setattr(shortening, "validate", failing)
    problem = _suite_problem(ws, "shelf_3x6_09objects.json", 6)
    events = list(Solver(ws, problem, "lrs", math.inf, strategy="staged", max_expansions=4000).events())
    end = events[-1]
    assert isinstance(end, Solved), end
    assert tried == [15, 15, 15]
    assert end.stats.plan_length == end.stats.first_plan_length == 15 and end.stats.shortened == 0
    # (left alone, the same query keeps its first shorter candidate: the test above)


def test_improve_shortcuts_a_detour_down_to_the_breadth_firstbfs_optimum(ws) -> None:
    """A plan that parks B twice and moves A away and back is shortcut to the optimum (3 actions,
    found independently by breadth-first search); every move still replays under the tables."""
    from slrs.rearrange.staged import improve, possible, shortest_within

    problem = problem_from_names(ws, *NON_MONOTONE, names=["A", "B"])
    reach = Reachability(ws.grasps, problem.goal, problem.shapes)
    task, start = TaskModel(reach), tuple(problem.start)
    names = [p.name for p in ws.scene.placements]
    x, y, z = names.index("r0c0"), names.index("r0c5"), names.index("r1c0")
    detour = [(1, x), (1, y), (0, z), (0, problem.goal[0]), (1, problem.goal[1])]
    assert possible(task, start, detour)
    better, _ = improve(task, start, detour)
    assert len(better) == bfs_optimum(task, start) == 3
    assert replay(reach, start, better) == tuple(problem.goal)
    direct, _ = shortest_within(task, start, tuple(problem.goal), 10, 10_000)
    assert direct is not None and len(direct) == 3
    assert shortest_within(task, start, tuple(problem.goal), 3, 10_000)[0] is None  # nothing shorter than 3


@pytest.mark.slow
def test_optimum_matches_breadth_first_search_and_its_early_bound_is_a_bound(ws) -> None:
    """staged.optimum (A*) against an independent breadth-first search over the same moves, in both
    reachability modes; stopped early it proves only a bound, never above the optimum; a frozen shelf
    (suite 12-object instance 13) is reported impossible."""
    from slrs.rearrange.staged import optimum

    for seed, n in ((3, 3), (11, 3), (21, 4), (5, 4)):
        problem = random_problem(ws, n, seed)
        for mode in ("approach", "grasp"):
            reach = Reachability(ws.grasps, problem.goal, problem.shapes, mode=mode)
            task, start = TaskModel(reach), tuple(problem.start)
            best = bfs_optimum(task, start)
            opt = optimum(task, start, 100_000)
            assert opt.proven and len(opt.moves) == opt.bound == best, (seed, mode)
            assert replay(reach, start, opt.moves) == tuple(problem.goal)
            early = optimum(task, start, 1)
            assert task.lower_bound(start) <= early.bound <= best
    frozen = _suite_problem(ws, "shelf_3x6_12objects.json", 13)
    task = TaskModel(Reachability(ws.grasps, frozen.goal, frozen.shapes))
    stuck = optimum(task, tuple(frozen.start), 100_000)
    assert stuck.impossible and stuck.moves is None


def test_improve_shortens_a_dense_shelf_plan_and_keeps_it_possible(ws) -> None:
    """9 objects on shelf_3x6 (suite instance 3): the goal-by-goal plan has 16 actions; shortcuts
    bring it down (to 13, the optimum found by A* over the same model)."""
    from slrs.rearrange.staged import StagedPlanner, improve

    problem = _suite_problem(ws, "shelf_3x6_09objects.json", 3)
    reach = Reachability(ws.grasps, problem.goal, problem.shapes)
    task, start = TaskModel(reach), tuple(problem.start)
    plan = StagedPlanner(task).plan(start)
    assert plan is not None
    better, spent = improve(task, start, plan)
    assert spent > 0 and task.lower_bound(start) <= len(better) < len(plan)
    assert replay(reach, start, better) == tuple(problem.goal)


def test_grasp_mode_motion_validation_commits_to_the_pick_grasp_its_transit_reached(ws) -> None:
    """LRS's validation (the paper's regime): once a transit reaches a pick grasp, the action fails if
    no transfer leaves from it, without going back to another pick grasp; approach mode tries them all."""
    import numpy as np

    from slrs.rearrange.motion import MotionFailure, MotionLayer, MotionStage

    problem = problem_from_names(ws, ["r0c2"], ["r0c4"], names=["A"])
    reach = Reachability(ws.grasps, problem.goal, problem.shapes, mode="grasp")
    picks = reach.object_grasps(0, problem.start[0], tuple(problem.start))
    assert len(picks) >= 2
    first_pre = int(ws.roadmap.pregrasp_node[picks[0]])

    class Finder:  # every empty-arm path exists; no carrying path leaves the first pick grasp's pre-grasp
        searches = 0

        def find(self, a, b, arr, skip, held, deadline):
            return None if held is not False and a == first_pre else [a, b]

        def edge_free(self, u, v, arr, skip, held):
            return True

    class AllFree:
        checks = 0

        def pairs_free(self, pairs, objects, held):
            return np.ones(len(pairs), dtype=bool)

    home = int(ws.roadmap.home_node)
    for commit in (False, True):
        layer = MotionLayer(ws, problem, reach, Finder(), AllFree(), commit_pick=commit)  # type: ignore[arg-type]
        res = layer.move(tuple(problem.start), home, 0, problem.goal[0], float("inf"))
        if commit:
            assert isinstance(res, MotionFailure) and res.stage == MotionStage.TRANSFER
        else:
            assert not isinstance(res, MotionFailure) and res.pick_grasp != picks[0]
    assert Solver(ws, problem, "lrs", reachability="grasp", strategy="random").motion.commit_pick
    assert not Solver(ws, problem, "lrs", strategy="random").motion.commit_pick
