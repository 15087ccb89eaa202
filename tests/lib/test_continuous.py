"""Continuous-time motion checks: the displacement bounds hold, a motion that cuts through an obstacle
between two free waypoints is rejected, and the safety margin is kept.
"""

from __future__ import annotations

import numpy as np
import pytest

from slrs.geometry.shapes import Box, Cylinder, Placed
from slrs.model.scene import load_scene
from slrs.validity.collision import CollisionChecker
from slrs.validity.continuous import MotionChecker
from slrs.validity.sweep import (
    axis_distances,
    step_bound_terms,
    tail_sums,
    velocity_bound,
)
from slrs.workspace import robot_for

CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


@pytest.fixture(scope="module")
def robot():
    return robot_for(load_scene())


def test_both_displacement_bounds_contain_every_box_corner_motion(robot) -> None:
    """For random samples and steps, no corner of any body's box moves farther than either bound,
    in the world and seen from every earlier FK frame (what the self-contact check relies on)."""
    from slrs.validity.sweep import chain_reach

    rng = np.random.default_rng(7)
    bodies = robot.bodies
    frame = np.array([b.frame for b in bodies])
    offset = np.stack([b.offset for b in bodies])
    centre = np.stack([b.obb_centre for b in bodies])
    rot = np.stack([b.obb_rot for b in bodies])
    half = np.stack([b.obb_half for b in bodies])
    reach = chain_reach(robot, frame, offset, centre, half)
    for _ in range(60):
        q0 = rng.uniform(robot.lower, robot.upper) * 0.8
        delta = rng.normal(0, 0.4, robot.dof) * rng.uniform(0.1, 2.5)
        F0 = robot.frames(q0[None])
        T0 = np.stack([F0[0, frame[p]] @ offset[p] for p in range(len(bodies))])
        C = (np.einsum("pij,pj->pi", T0[:, :3, :3], centre) + T0[:, :3, 3])[:, None]
        R = np.einsum("pij,pjk->pik", T0[:, :3, :3], rot)[:, None]
        r = axis_distances(F0, C, R, frame, half, robot.joint_axes, robot.joint_prismatic)
        a, b = step_bound_terms(delta[None], r, reach)
        A1, B1 = tail_sums(a)[0], tail_sums(b)[0]
        A2, B2 = (x[0] for x in velocity_bound(F0, C, R, frame, half, robot.joint_axes, robot.joint_prismatic,
                                               delta[None], reach))
        for s in (0.02, 0.3, 1.0):
            F1 = robot.frames((q0 + s * delta)[None])
            for p in range(len(bodies)):
                local = centre[p] + (CORNERS * half[p]) @ rot[p].T
                X0 = local @ T0[p][:3, :3].T + T0[p][:3, 3]
                T1 = F1[0, frame[p]] @ offset[p]
                X1 = local @ T1[:3, :3].T + T1[:3, 3]
                for f in range(frame[p] + 1):
                    Y0 = (X0 - F0[0, f, :3, 3]) @ F0[0, f, :3, :3]
                    Y1 = (X1 - F1[0, f, :3, 3]) @ F1[0, f, :3, :3]
                    moved = np.linalg.norm(Y1 - Y0, axis=1).max()
                    for A, B in ((A1, B1), (A2, B2)):
                        assert moved <= A[f, p] * s + B[f, p] * s * s + 1e-9, (p, f, s)


def test_a_motion_through_a_box_between_free_waypoints_is_rejected(robot) -> None:
    """A small box where the gripper passes halfway along a shoulder-pan swing: both waypoints are free,
    the old check sampled at the swing's length passes it, the continuous-time check does not."""
    scene = load_scene()
    qm = np.array(scene.spec.robot.home)
    k = [b.link for b in robot.bodies].index("ee_link")
    T = robot.body_poses(qm[None])[0, k]
    pose = np.eye(4)
    pose[:3, 3] = T[:3, :3] @ robot.bodies[k].obb_centre + T[:3, 3]
    checker = CollisionChecker(robot, [Placed(Box((0.004, 0.004, 0.004)), pose, "probe")], Cylinder(0.02, 0.12))
    found = None
    for swing in (0.04, 0.05, 0.06, 0.07, 0.09, 0.12, 0.15):
        d = np.zeros(robot.dof)
        d[0] = swing
        free = checker.configs_free(np.stack([qm - d, qm, qm + d]))
        if free[0] and not free[1] and free[2]:
            found = (qm - d, qm + d, 2 * swing)
            break
    assert found is not None, "no swing with free ends and a colliding middle"
    qa, qb, step = found
    assert checker.edges_free(qa[None], qb[None], step)[0]  # the sampled check sees only the waypoints
    motion = MotionChecker(checker, 0.0, (), step)
    assert not motion.segments_free(qa, qb)[0]
    assert not motion.segments_free(qa, qb, resolution=step / 64)[0]  # the answer does not depend on the start
    # Away from the probe (the swing shifted by a quarter turn) the same motion is free.
    far = np.zeros(robot.dof)
    far[0] = 1.5
    assert checker.configs_free(np.stack([qa + far, qb + far])).all()
    assert motion.segments_free(qa + far, qb + far)[0]


def test_the_margin_keeps_motions_clear(robot) -> None:
    """A configuration 1 mm from a wall passes with no margin and fails with a 3 mm one."""
    scene = load_scene()
    qm = np.array(scene.spec.robot.home)
    T = robot.body_poses(qm[None])[0]
    verts = np.vstack([b.mesh.vertices @ T[k, :3, :3].T + T[k, :3, 3] for k, b in enumerate(robot.bodies)])
    front = verts[np.argmax(verts[:, 0])]
    pose = np.eye(4)
    pose[:3, 3] = [front[0] + 0.001 + 0.01, front[1], front[2]]  # a 2 cm thick wall 1 mm beyond the arm
    checker = CollisionChecker(robot, [Placed(Box((0.02, 0.3, 0.3)), pose, "wall")], Cylinder(0.02, 0.12))
    assert checker.configs_free(qm[None])[0]
    assert MotionChecker(checker, 0.0).configs_clear(qm[None], check_self=False)[0]
    assert not MotionChecker(checker, 0.003).configs_clear(qm[None], check_self=False)[0]


def test_motions_called_free_with_a_held_object_are_free_when_densely_sampled(robot) -> None:
    """With a held object, objects and the shelf: whatever the continuous check calls free, the sampled
    check at resolution/8 (CollisionChecker, no margin) finds free too."""
    from slrs.grasping.grasps import held_object, home_config

    scene = load_scene()
    checker = CollisionChecker(robot, scene.statics, scene.cylinder, scene.spec.robot.gripper_links,
                               home=home_config(scene, robot))
    motion = MotionChecker(checker, 0.003, scene.support_names() if hasattr(scene, "support_names") else (), 0.05)
    rng = np.random.default_rng(0)
    q = home_config(scene, robot)
    Qa, Qb = q + rng.normal(0, 0.3, (20, robot.dof)), q + rng.normal(0, 0.3, (20, robot.dof))
    objects = scene.object_centres()[[0, 5]]
    free = motion.segments_free(Qa, Qb, objects, held_object(scene))
    assert free.any()
    assert checker.edges_free(Qa[free], Qb[free], 0.05 / 8, objects, held_object(scene)).all()


def test_roadmap_edges_are_free_at_eight_times_the_resolution(ws) -> None:
    """Roadmap edges (a seeded sample of them) sampled at resolution / 8 touch neither the statics nor the
    arm itself (CollisionChecker.configs_free, contact only), and keep the margin from the statics at
    those samples (MotionChecker.configs_clear)."""
    rm = ws.roadmap
    rng = np.random.default_rng(0)
    edges = rng.choice(len(rm.edges), min(150, len(rm.edges)), replace=False)
    qa, qb = rm.nodes[rm.edges[edges, 0]], rm.nodes[rm.edges[edges, 1]]
    free = ws.checker.edges_free(qa, qb, rm.resolution / 8)
    assert free.all(), f"{int((~free).sum())} of {len(edges)} roadmap edges collide at resolution/8"
    from slrs.validity.interpolation import interpolate_many

    Q, _ = interpolate_many(qa, qb, rm.resolution / 8)
    assert ws.motion.margin > 0 and ws.motion.configs_clear(Q).all()
