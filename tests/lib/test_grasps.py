"""Grasps reach their placements (checked by FK), are free of the shelf, and blockers are right."""

from __future__ import annotations

import numpy as np

from slrs.geometry.transforms import translation
from slrs.grasping.grasps import grasp_frame
from slrs.validity.interpolation import interpolate
from tests.independent import ReferenceArm, fcl_box, fcl_cylinder


def test_every_usable_placement_has_a_grasp(ws) -> None:
    assert set(ws.grasps.placement.tolist()) == set(range(len(ws.scene.placements)))


def test_grasps_put_the_grasp_point_on_the_object_within_a_millimetre(ws) -> None:
    sc, g = ws.scene, ws.grasps
    off = translation([0, 0, sc.spec.robot.grasp_offset])
    T = ws.robot.tool_pose(g.q) @ off
    for i in range(len(g)):
        want = grasp_frame(sc.placements[g.placement[i]].base + [0, 0, sc.grasp_height], g.yaw[i])
        assert np.linalg.norm(T[i, :3, 3] - want[:3, 3]) < 1e-3
        np.testing.assert_allclose(T[i, :3, :3], want[:3, :3], atol=1e-3)
    # The pre-grasp is the grasp retreated along the approach direction.
    P = ws.robot.tool_pose(g.pre_q) @ off
    d = sc.planner.pregrasp_distance
    retreat = T[:, :3, 3] - P[:, :3, 3]
    np.testing.assert_allclose(np.linalg.norm(retreat, axis=1), d, atol=1e-3)
    np.testing.assert_allclose(retreat / d, T[:, :3, 2], atol=2e-2)


def test_grasps_are_free_of_the_shelf_by_an_independent_check(ws) -> None:
    ref = ReferenceArm(ws.robot.urdf_path, ws.scene.base_pose, ws.robot.joint_names)
    shelf = [fcl_box(b.size, b.pose) for b in ws.scene.shelf_boxes]
    for q in np.vstack([ws.grasps.q, ws.grasps.pre_q]):
        assert not ref.hits(q, shelf)


def _touch(a, b) -> bool:
    import fcl

    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def test_blocker_tables_match_an_independent_check(ws) -> None:
    """An object at p blocks grasp g when the arm comes within the safety margin of it on the approach.
    Sampled at 1/16 of the resolution with fcl cylinders grown here: touching one grown by margin/sqrt(2)
    (every point of it within the margin) must be a blocker; missing one grown by the margin + 2 mm (more
    than the arm moves between those samples) must not. The same for the grasp configuration alone."""
    ref = ReferenceArm(ws.robot.urdf_path, ws.scene.base_pose, ws.robot.joint_names)
    sc, g = ws.scene, ws.grasps
    centres = sc.object_centres()
    m = sc.planner.safety_margin
    assert m > 0
    r, h = sc.cylinder.radius, sc.cylinder.height
    rng = np.random.default_rng(4)
    back = [i for i in range(len(g)) if sc.placements[g.placement[i]].row == 2]
    for i in rng.choice(back, 4, replace=False):
        path = interpolate(g.pre_q[i], g.q[i], sc.planner.resolution / 16)
        others = [p for p in range(len(centres)) if p != g.placement[i]]
        inner = {p: fcl_cylinder(r + m / np.sqrt(2), h + 2 * m / np.sqrt(2), centres[p]) for p in others}
        outer = {p: fcl_cylinder(r + m + 0.002, h + 2 * (m + 0.002), centres[p]) for p in others}
        near = dict.fromkeys(others, False)
        far = dict.fromkeys(others, True)
        near_g, far_g = dict.fromkeys(others, False), dict.fromkeys(others, True)
        for k, q in enumerate(path):
            links = [o for _, o in ref.posed(q)]
            for p in others:
                a = any(_touch(o, inner[p]) for o in links)
                b = any(_touch(o, outer[p]) for o in links)
                near[p] |= a
                far[p] &= not b
                if k == len(path) - 1:
                    near_g[p], far_g[p] = a, not b
        for p in others:
            assert not (near[p] and not g.pick_blockers[i, p, 0]), (i, p)
            assert not (far[p] and g.pick_blockers[i, p, 0]), (i, p)
            # Grasp mode: the grasp configuration alone (the end of the approach).
            assert not (near_g[p] and not g.pick_blockers_grasp[i, p, 0]), (i, p)
            assert not (far_g[p] and g.pick_blockers_grasp[i, p, 0]), (i, p)
    # A straight-in grasp of the back row needs the cell in front of it (same column) empty.
    straight = [i for i in back if abs(g.yaw[i]) < 1e-9]
    assert straight
    for i in straight:
        p = sc.placements[g.placement[i]]
        assert g.pick_blockers[i, sc.placement(f"r1c{p.col}").index]


def test_carrying_never_frees_a_blocked_approach(ws) -> None:
    g = ws.grasps
    assert np.all(g.place_blockers | ~g.pick_blockers)
    assert (g.place_blockers.sum() >= g.pick_blockers.sum()) and g.pick_blockers.any()
    # The grasp configuration is the approach's last one: grasp-mode tables are subsets, and strictly
    # smaller on this shelf (the approach sweeps through cells the grasp itself does not touch).
    assert np.all(g.place_blockers_grasp | ~g.pick_blockers_grasp)
    assert np.all(g.pick_blockers | ~g.pick_blockers_grasp) and np.all(g.place_blockers | ~g.place_blockers_grasp)
    assert g.pick_blockers_grasp.sum() < g.pick_blockers.sum()
