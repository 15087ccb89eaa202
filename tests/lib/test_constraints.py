"""Reachability constraints: known blocking situations, and agreement with the motion checks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from slrs.rearrange.constraints import Reachability

# Placement indices on shelf_3x6 (row-major, back corners excluded).
R0C0, R0C2, R0C5, R1C0, R1C2, R2C2 = 0, 2, 5, 6, 8, 13


def _approach_hits(ws, g: int, occupied: list[int], carrying: bool) -> bool:
    """Does the pre-grasp -> grasp approach of grasp g come within the safety margin of an object on one of
    `occupied` (the continuous-time check every motion gets)?"""
    objs = ws.scene.object_centres()[occupied]
    return not ws.motion.segments_free(ws.grasps.pre_q[g], ws.grasps.q[g], objs, ws.held if carrying else None,
                                       check_self=False, check_static=False)[0]


def test_an_object_in_front_blocks_every_pick_grasp_behind_it(ws) -> None:
    # A on r1c2 (goal r0c0) stands right behind B on r0c2 (goal r0c5).
    reach = Reachability(ws.grasps, (R0C0, R0C5))
    v = reach.violates(0, (R1C2, R0C2))
    assert v is not None and v.rule == "pick" and v.blockers == (1,)
    assert "every pick grasp of A at r1c2 is blocked by B" in v.describe(("A", "B"), ws.scene.placement_names())
    assert reach.violates(1, (R1C2, R0C2)) is None
    assert reach.violates(0, (R1C2, R0C5)) is None
    # The same, confirmed by the motion check: every grasp of r1c2 comes too close to an object on r0c2.
    for g in ws.grasps.of_placement(R1C2):
        assert _approach_hits(ws, int(g), [R0C2], carrying=False)


def test_occupied_goal_blocked_place_and_the_forward_check(ws) -> None:
    reach = Reachability(ws.grasps, (R0C2, R2C2))
    # A's goal is B's place: occupied. B's goal r2c2 is behind A on r1c2: place blocked.
    assert reach.violates(0, (R1C2, R0C2)).rule == "occupied"
    v = reach.violates(1, (R1C2, R0C2))
    assert v.rule == "place" and v.obj == 1 and v.blockers == (0,)
    # Forward: C (r1c0 -> r0c2) parked at its goal in front of A (r1c2, not at goal) would block A forever.
    reach = Reachability(ws.grasps, (R0C5, R0C2))
    v = reach.violates(1, (R1C2, R1C0))
    assert v.rule == "forward-pick" and v.obj == 0 and v.blockers == (1,)
    assert reach.violates(0, (R1C2, R1C0)) is None


def test_free_grasps_agree_with_the_approach_motion_checks(ws) -> None:
    reach = Reachability(ws.grasps, ())
    rng = np.random.default_rng(3)
    P = len(ws.scene.placements)
    for _ in range(12):
        p, *occ = rng.choice(P, 4, replace=False).tolist()
        for carrying in (False, True):
            free = set(reach.free_grasps(p, occ, carrying).tolist())
            for g in ws.grasps.of_placement(p):
                assert (int(g) in free) == (not _approach_hits(ws, int(g), occ, carrying)), (p, occ, g, carrying)


@settings(max_examples=60, deadline=None)
@given(st.permutations(range(16)).map(lambda xs: xs[:6]))
def test_a_move_passes_exactly_when_both_ends_have_a_free_grasp_and_nobody_gets_stuck(ws, picks) -> None:
    start, goal = tuple(picks[:3]), tuple(picks[3:])
    reach = Reachability(ws.grasps, goal)
    for o in range(3):
        others = [start[j] for j in range(3) if j != o]
        ok = (goal[o] not in others and len(reach.free_grasps(start[o], others)) > 0
              and len(reach.free_grasps(goal[o], others, carrying=True)) > 0)
        v = reach.violates(o, start)
        if not ok:
            assert v is not None and v.rule in ("occupied", "pick", "place")
        else:
            assert v is None or v.rule.forward
