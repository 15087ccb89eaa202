"""Problems: from the scene file, from placement names, and random from a seed."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slrs.grasping.grasps import GraspSet
from slrs.rearrange.problem import (
    ProblemError,
    problem_from_names,
    problem_from_scene,
    random_problem,
    usable_placements,
)


def test_scene_problem_matches_the_scene_file(ws) -> None:
    p = problem_from_scene(ws)
    assert p.names == ("red", "green", "blue")
    assert p.placement_names(p.start) == ["r0c1", "r1c3", "r2c2"]
    assert p.placement_names(p.goal) == ["r2c4", "r0c3", "r1c1"]


def test_named_problem_and_its_errors(ws) -> None:
    p = problem_from_names(ws, ["r0c0", "r1c2"], ["r0c5", "r2c3"])
    assert p.start == (0, 8) and p.goal == (5, 14) and p.names == ("red", "green")
    assert problem_from_names(ws, [f"r0c{i}" for i in range(4)], [f"r1c{i}" for i in range(4)]).names[-1] == "obj3"
    with pytest.raises(ProblemError, match="'r9c9' is not a placement"):
        problem_from_names(ws, ["r9c9"], ["r0c0"])
    with pytest.raises(ProblemError, match="'r2c0' is excluded"):
        problem_from_names(ws, ["r0c1"], ["r2c0"])
    with pytest.raises(ProblemError, match="start placement 'r0c1' given to both"):
        problem_from_names(ws, ["r0c1", "r0c1"], ["r0c2", "r0c3"])
    with pytest.raises(ProblemError, match="2 start placements but 1 goal"):
        problem_from_names(ws, ["r0c1", "r0c2"], ["r0c3"])
    with pytest.raises(ProblemError, match="duplicate object names"):
        problem_from_names(ws, ["r0c1", "r0c2"], ["r0c3", "r0c4"], names=["a", "a"])


def test_a_placement_without_grasps_is_refused(ws) -> None:
    g = ws.grasps
    keep = g.placement != 3  # pretend nothing can grasp r0c3
    fewer = GraspSet(g.placement[keep], g.yaw[keep], g.q[keep], g.pre_q[keep],
                     g.pick_blockers[keep], g.place_blockers[keep])
    ws2 = dataclasses.replace(ws, grasps=fewer)
    assert 3 not in usable_placements(ws2)
    with pytest.raises(ProblemError, match="goal placement 'r0c3' of 'red' has no grasp"):
        problem_from_names(ws2, ["r0c1"], ["r0c3"])
    for seed in range(20):
        p = random_problem(ws2, 6, seed)
        assert 3 not in p.start + p.goal


def test_random_problems_are_seeded_distinct_and_every_object_moves(ws) -> None:
    usable = set(usable_placements(ws).tolist())
    assert len(usable) == 16
    seen = set()
    for seed in range(30):
        p = random_problem(ws, 3, seed)
        assert p == random_problem(ws, 3, seed)
        assert len(set(p.start)) == 3 and len(set(p.goal)) == 3
        assert all(a != b for a, b in zip(p.start, p.goal))
        assert set(p.start + p.goal) <= usable
        seen.add((p.start, p.goal))
    assert len(seen) == 30
    with pytest.raises(ProblemError, match="cannot place 17 objects on 16"):
        random_problem(ws, 17, 0)
    full = random_problem(ws, 16, 1)
    assert sorted(full.start) == sorted(full.goal) == list(range(16))
    assert np.all(np.array(full.start) != np.array(full.goal))
