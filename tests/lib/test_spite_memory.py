"""SPITE's memory of exact results, and the sLRS prune it allows (slrs.spite.labels, weighting.known_to_fail).

An exact result for a roadmap edge depends only on the objects whose boxes meet the edge's
swept volume, so SPITE brings it back when the same objects stand in the same places again.
The references here are fresh exact checks (a new EdgeValidator, which knows nothing) and an
exact, uncapped roadmap search of the motion layer.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from slrs.rearrange.constraints import Reachability
from slrs.rearrange.events import ActionFailed, Solved
from slrs.rearrange.motion import LazyRoadmap, MotionFailure, MotionLayer, verify_actions
from slrs.rearrange.problem import random_problem
from slrs.rearrange.solver import Solver
from slrs.roadmap.lazy import EdgeValidator
from slrs.spite.labels import INVALID, UNKNOWN, VALID, Spite


def test_an_exact_result_comes_back_when_the_same_object_stands_there_again(ws, fresh_spite):
    """Known answer from the grasp tables: an object at p blocks the approach edge of grasp g."""
    sp = fresh_spite()
    rm, gs = ws.roadmap, ws.grasps
    base = ws.scene.object_centres()
    g, p = (int(x[0]) for x in np.nonzero(gs.pick_blockers[:, :, 0]))
    e = rm.edge_of(int(rm.pregrasp_node[g]), int(rm.grasp_node[g]))
    sp.set_arrangement({"blocker": base[p]})
    blocked = np.nonzero(sp.edge_labels() == UNKNOWN)[0]
    v = EdgeValidator(ws)
    free = sp.edges_free(blocked, v)
    assert v.checks == len(blocked) and not free[blocked == e][0] and free.any()
    assert sp.edge_labels()[e] == INVALID

    far = int(np.argmax(np.linalg.norm(base - base[p], axis=1)))
    sp.update("blocker", base[far])
    assert sp.edge_labels()[e] != INVALID
    sp.update("blocker", base[p])
    assert sp.edge_labels()[e] == INVALID  # back without a check
    again = EdgeValidator(ws)
    assert np.array_equal(sp.edges_free(blocked, again), free) and again.checks == 0
    assert sp.recalled >= len(blocked)

    # another object in the same place is the same obstacle; the result stays tied to the place
    sp.set_arrangement({"other": base[p]})
    assert sp.edge_labels()[e] == INVALID


@pytest.mark.parametrize("held", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_every_answer_given_without_a_check_agrees_with_a_fresh_exact_check(ws, fresh_spite, held, seed):
    """Random arrangements of three objects, revisiting the same placements; every edge the memory
    answers without asking its validator (VALID, checked free, INVALID) is checked again from scratch."""
    rng = np.random.default_rng(seed)
    sp = fresh_spite()
    base = ws.scene.object_centres()
    places = rng.choice(len(base), size=6, replace=False)  # few placements, so arrangements recur
    answered = 0
    for _ in range(14):
        arr = rng.choice(places, size=3, replace=False)
        sp.set_arrangement({f"o{i}": base[q] for i, q in enumerate(arr)})
        lab = sp.edge_labels(held)
        cand = np.nonzero(lab != VALID)[0]
        if not len(cand):
            continue
        ask = rng.choice(cand, size=min(40, len(cand)), replace=False)
        counting = EdgeValidator(ws)
        got = sp.edges_free(ask, counting, held)
        known = lab[ask] == INVALID
        if counting.checks < len(ask) or known.any():
            objects = list(sp.placed.values())
            truth = EdgeValidator(ws).edges_free(ask, objects, held)
            assert np.array_equal(got, truth)
            answered += len(ask) - counting.checks
    assert answered > 0  # the memory answered some (else this test checked nothing)


def test_slrs_prunes_only_moves_the_exact_motion_search_cannot_do(front_ws):
    """A grasp-mode trial on shelf_3x6_front where LRS prunes 6 times: sLRS prunes 3 moves when it
    generates them because SPITE already knows they have no motion. Each such move is checked
    with an exact, uncapped roadmap search over every grasp pair: none has a motion. The plan
    found is re-checked exactly."""
    front = front_ws
    problem = random_problem(front, 3, 39)
    solver = Solver(front, problem, "slrs", math.inf, seed=39, spite=Spite.build(front), reachability="grasp",
                    max_expansions=60, strategy="random")  # a work bound, not seconds (needs 15)
    known: list[ActionFailed] = []
    end = None
    for ev in solver.events():
        if isinstance(ev, ActionFailed) and ev.known:
            known.append(ev)
        end = ev
    assert isinstance(end, Solved)
    assert verify_actions(front, problem, list(end.plan.actions)) == []
    assert end.stats.spite_prunes >= len(known) > 0  # (perturbations skip known-failing buffer moves too, unseen)
    reach = Reachability(front.grasps, problem.goal, problem.shapes, mode="grasp")
    exact = EdgeValidator(front)
    layer = MotionLayer(front, problem, reach, LazyRoadmap(front, exact, max_searches=None, problem=problem), exact)
    home = int(front.roadmap.home_node)
    for ev in known[:6]:
        parent = solver.nodes[ev.node.parent]
        robot = parent.robot if parent.actual and parent.robot is not None else home
        res = layer.move(parent.arr, robot, ev.node.moved, ev.node.arrangement[ev.node.moved], float("inf"))
        assert isinstance(res, MotionFailure), ev


def test_a_move_is_known_to_fail_only_after_exact_checks_found_it(front_ws):
    """Before any exact check SPITE knows of no collision with an object, so no move is known to fail
    (whatever its likelihood); once the motion layer's search has failed a move, SPITE knows it, and the
    move is known to fail again when the same objects stand in the same places."""
    from slrs.rearrange.motion import SpitePaths
    from slrs.rearrange.weighting import known_to_fail

    front = front_ws
    sp = Spite.build(front)
    home = int(front.roadmap.home_node)
    seen_fail = False
    for seed in range(50):
        if seen_fail and seed >= 6:
            break
        problem = random_problem(front, 3, seed)
        reach = Reachability(front.grasps, problem.goal, problem.shapes, mode="grasp")
        for o in range(3):
            arr, to = tuple(problem.start), problem.goal[o]
            if to in arr or reach.violates(o, arr) is not None:
                continue
            fresh = Spite(front, sp.vol, 0.0, True)
            assert not known_to_fail(front, fresh, problem.names, arr, o, to, home, reach)
            v = EdgeValidator(front)
            layer = MotionLayer(front, problem, reach, SpitePaths(front, problem, fresh, v), v)
            if isinstance(layer.move(arr, home, o, to, float("inf")), MotionFailure):
                seen_fail = True
                assert known_to_fail(front, fresh, problem.names, arr, o, to, home, reach)
    assert seen_fail  # some start move fails (else the second half checked nothing)
