"""Exact collision checking against fcl objects built independently in the test."""

from __future__ import annotations

import numpy as np
import pytest

from slrs.grasping.grasps import sampling_bounds
from slrs.validity.interpolation import interpolate, interpolate_many
from tests.independent import ReferenceArm, fcl_box, fcl_cylinder


@pytest.fixture(scope="module")
def ref(ws) -> ReferenceArm:
    return ReferenceArm(ws.robot.urdf_path, ws.scene.base_pose, ws.robot.joint_names)


def test_home_is_free_and_a_gripper_sunk_into_the_board_is_not(ws, ref) -> None:
    from slrs.geometry.transforms import translation
    from slrs.grasping.grasps import grasp_frame
    from slrs.grasping.ik import solve_ik

    ch = ws.checker
    assert ch.configs_free(ws.home[None])[0]
    shelf = [fcl_box(b.size, b.pose) for b in ws.scene.shelf_boxes]
    assert not ref.hits(ws.home, shelf)
    # Ask IK for the grasp point 1 cm inside the board under a front placement.
    p = ws.scene.placements[2]
    target = grasp_frame(p.base - [0.0, 0.0, 0.01], 0.0)
    seeds = ws.grasps.q[ws.grasps.of_placement(2)]
    sol = solve_ik(ws.robot, target, seeds, translation([0, 0, ws.scene.spec.robot.grasp_offset]))
    assert len(sol.q) > 0
    assert ref.hits(sol.q[0], shelf)
    assert not ch.configs_free(sol.q[:1])[0]


def test_shelf_collisions_match_independent_fcl_on_dense_samples(ws, ref) -> None:
    rng = np.random.default_rng(7)
    lo, hi = sampling_bounds(ws.scene, ws.robot)
    # Half near grasps (close to the shelf, where answers are hard), half uniform.
    near = ws.grasps.q[rng.integers(0, len(ws.grasps), 150)] + rng.normal(0, 0.25, (150, 6))
    Q = np.vstack([near, rng.uniform(lo, hi, (150, 6))])
    shelf = [fcl_box(b.size, b.pose) for b in ws.scene.shelf_boxes]
    ours = ws.checker.configs_free(Q, check_self=False)
    theirs = np.array([not ref.hits(q, shelf) for q in Q])
    assert 0.1 < theirs.mean() < 0.9
    assert np.array_equal(ours, theirs)


def test_object_collisions_match_independent_fcl(ws, ref) -> None:
    rng = np.random.default_rng(8)
    sc = ws.scene
    centres = sc.object_centres()
    Q, want = [], []
    for g in rng.choice(len(ws.grasps), 60, replace=False):
        p = rng.integers(len(centres))
        c = centres[p] + np.r_[rng.normal(0, 0.03, 2), 0.0]
        q = ws.grasps.q[g] + rng.normal(0, 0.05, 6)
        cyl = fcl_cylinder(sc.cylinder.radius, sc.cylinder.height, c)
        Q.append((q, c))
        want.append(not ref.hits(q, [cyl]))
    got = [ws.checker.configs_free(q[None], objects=c[None], check_self=False, check_static=False)[0] for q, c in Q]
    assert 0 < np.mean(want) < 1
    assert got == want


def test_held_cylinder_is_checked_against_the_shelf(ws) -> None:
    # Carrying an object at a grasp: the object sits between the fingers, clear of the board.
    q = ws.grasps.q[0]
    assert ws.checker.configs_free(q[None], held=ws.held)[0]
    # Lower the wrist until the held cylinder would pass through the board.
    sunk = ws.grasps.q[0].copy()
    T = ws.robot.tool_pose(sunk)
    held_T = T[0] @ ws.held.tool_T_object
    shelf = [fcl_box(b.size, b.pose) for b in ws.scene.shelf_boxes]
    cyl = fcl_cylinder(ws.held.cylinder.radius, ws.held.cylinder.height, held_T[:3, 3] - [0, 0, 0.03], held_T[:3, :3])
    from fcl import CollisionRequest, CollisionResult, collide

    assert any(collide(cyl, s, CollisionRequest(), CollisionResult()) for s in shelf)
    moved = ws.held.tool_T_object.copy()
    moved[:3, 3] += (T[0, :3, :3].T @ np.array([0, 0, -0.03]))
    from slrs.validity.collision import Held

    assert not ws.checker.configs_free(q[None], held=Held(ws.held.cylinder, moved), check_self=False)[0]


def test_self_collision_is_detected(ws) -> None:
    q = np.array([0.0, -1.5, 2.9, 0.0, 0.0, 0.0])  # elbow folded back onto the upper arm
    assert not ws.checker.configs_free(q[None], check_static=False)[0]
    assert ws.checker.configs_free(q[None], check_static=False, check_self=False)[0]


def test_interpolation_respects_the_resolution() -> None:
    qa, qb = np.zeros(6), np.array([0.31, -0.1, 0, 0, 0, 0.05])
    path = interpolate(qa, qb, 0.05)
    assert np.allclose(path[0], qa) and np.allclose(path[-1], qb)
    assert np.max(np.abs(np.diff(path, axis=0))) <= 0.05 + 1e-12
    Q, owner = interpolate_many(np.stack([qa, qb]), np.stack([qb, qa]), 0.05)
    np.testing.assert_allclose(Q[owner == 0], path, atol=1e-12)


def test_edges_free_agrees_with_configs_free_on_each_intermediate(ws) -> None:
    rng = np.random.default_rng(9)
    rm = ws.roadmap
    sel = rng.choice(len(rm.edges), 60, replace=False)
    objects = ws.scene.object_centres()[[1, 7, 12]]
    a, b = rm.nodes[rm.edges[sel, 0]], rm.nodes[rm.edges[sel, 1]]
    got = ws.checker.edges_free(a, b, rm.resolution, objects=objects)
    want = [ws.checker.configs_free(interpolate(x, y, rm.resolution), objects=objects).all() for x, y in zip(a, b)]
    assert list(got) == want


def test_held_cylinder_is_checked_at_its_own_size(ws) -> None:
    """A fatter carried cylinder reaches a neighbouring object that the scene's cylinder does not."""
    from slrs.geometry.shapes import Cylinder
    from slrs.validity.collision import Held

    sc = ws.scene
    g = int(ws.grasps.of_placement(sc.placement("r0c2").index)[0])
    neighbour = sc.object_centres()[sc.placement("r0c3").index][None]
    q = ws.grasps.q[g][None]
    thin = ws.held
    fat = Held(Cylinder(0.085, thin.cylinder.height), thin.tool_T_object)
    assert ws.checker.configs_free(q, objects=neighbour, held=thin)[0]
    assert not ws.checker.configs_free(q, objects=neighbour, held=fat)[0]
