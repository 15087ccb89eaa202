"""`check_plan`: replay a plan file from its own contents and report every collision or inconsistency.

Independent of the planner: the robot comes from the file's URDF, shapes and poses from the file, and every
straight motion between waypoints is checked in continuous time, keeping the file's safety margin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from slrs.geometry.shapes import Placed, Shape, pose_yaw
from slrs.model.plan_format import PlanFile, plan_shapes, urdf_sha256
from slrs.model.robot import RobotError, load_robot, resolve_uri
from slrs.validity.collision import CollisionChecker, Held
from slrs.validity.continuous import MotionChecker


def _same_place(shape: Shape, a: np.ndarray, b: np.ndarray, tol: float) -> float | None:
    """None if `shape` at poses a and b fills the same space (up to its symmetry about its axis), else the offset (m).

    tol bounds the distance (m) and, in radians, the tilt and turn.
    """
    d = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    if d > tol:
        return d
    if float(a[:3, 2] @ b[:3, 2]) < np.cos(tol):
        return tol  # tilted against each other
    period = shape.symmetry
    if period > 0:
        r = (pose_yaw(a) - pose_yaw(b)) % period
        if min(r, period - r) > tol:
            return tol  # turned against each other
    return None


def _robot_file(plan: PlanFile, base_dir: Path | None) -> tuple[Path | None, str | None]:
    """The plan's URDF on disk (package URI resolved, relative path taken from the plan file's folder),
    or (None, problem)."""
    r = plan.robot
    try:
        if r.urdf.startswith("package://") or r.urdf.startswith("file://"):
            path = resolve_uri(r.urdf)
        else:
            path = Path(r.urdf)
            if not path.is_absolute():
                path = (base_dir or Path.cwd()) / path
    except RobotError as e:
        return None, f"robot.urdf: {e}"
    if not path.is_file():
        return None, f"robot.urdf: {str(path)!r} is not a file"
    if r.urdf_sha256 is not None and urdf_sha256(path) != r.urdf_sha256:
        return None, f"robot.urdf: {str(path)!r} is not the URDF the plan was made with (sha256 differs)"
    return path, None


def check_plan(plan: PlanFile, tolerance: float = 1e-6, base_dir: str | Path | None = None) -> list[str]:
    """Replay a plan file from its own contents; a list of problems (empty: free and consistent).

    Every straight motion between waypoints is checked in continuous time (slrs.validity.continuous),
    keeping the file's safety margin (version 3; older files: contact only) from the statics and the
    objects standing at that step (each with its own shape; the carried one in the gripper, resting
    allowed on the support surfaces), and free of self-contact except the exempt link pairs. Also:
    waypoints at most `resolution` apart and continuous from home (version 3), and each transfer picks
    the object where it stands and puts it at `to`. `base_dir`: the plan file's folder (default: the
    one load_plan read it from), for a URDF named by a relative path.
    """
    r = plan.robot
    folder = Path(base_dir) if base_dir is not None else plan.base_dir
    urdf, problem = _robot_file(plan, folder)
    if urdf is None:
        return [problem or "robot.urdf: not found"]
    try:
        robot = load_robot(urdf, r.tool_link, np.array(r.base_pose), fixed_joints=r.held_joints)
    except RobotError as e:  # held_joints naming joints the URDF does not have, or values outside limits
        return [f"robot: {e}"]
    if list(robot.joint_names) != r.joint_names:
        return [f"robot: joint names {r.joint_names} do not match the URDF's {list(robot.joint_names)}"]
    if not plan.objects:
        return ["the plan has no objects"]
    errors: list[str] = []
    for link in r.gripper_links + [x for p in (r.exempt_pairs or []) for x in p]:
        if link not in robot.link_names:
            return [f"robot: {link!r} is not a link of {robot.name!r}"]
    home = None if r.home is None else np.array(r.home)
    if home is not None and not robot.within_limits(home[None])[0]:
        errors.append("robot.home: outside the joint limits")
    statics, shapes, held_shapes = plan_shapes(plan, "<plan>")
    checker = CollisionChecker(robot, statics, shapes[plan.objects[0].name], r.gripper_links, home=home)
    if r.exempt_pairs is not None:  # the file's exemptions, not the ones this checker would derive
        exempt = {frozenset(p) for p in r.exempt_pairs}
        names = checker.body_names
        checker.self_pairs = np.array([(i, j) for i in range(len(names)) for j in range(i + 1, len(names))
                                       if frozenset((names[i], names[j])) not in exempt
                                       and names[i] != names[j]], dtype=int).reshape(-1, 2)
    supports = plan.support_surfaces if plan.support_surfaces is not None else \
        [b.name for b in statics if b.name.startswith("board")]
    motion = MotionChecker(checker, plan.safety_margin, supports, plan.resolution)
    where = {o.name: np.array(o.start_pose) for o in plan.objects}
    goal = {o.name: np.array(o.goal_pose) for o in plan.objects}
    prev = home
    for k, act in enumerate(plan.actions):
        tag = f"action {k + 1} ({act.object} {act.from_} -> {act.to})"
        if act.object not in where:
            errors.append(f"{tag}: unknown object")
            continue
        shape = shapes[act.object]
        if _same_place(shape, where[act.object], np.array(act.from_pose), 1e-6) is not None:
            errors.append(f"{tag}: the object is not standing at from_pose")
        for j, m in enumerate(act.motions):
            P = np.array(m.path, dtype=float)
            if prev is not None and np.max(np.abs(P[0] - prev)) > tolerance:
                start = "at home" if k == 0 and j == 0 else "where the previous motion ended"
                errors.append(f"{tag}: {m.kind} does not start {start}")
            if len(P) > 1 and np.max(np.abs(np.diff(P, axis=0))) > plan.resolution + tolerance:
                errors.append(f"{tag}: {m.kind} has waypoints more than {plan.resolution} rad apart")
            held = None
            others = [Placed(shapes[n], T, n) for n, T in where.items() if n != (m.held or "")]
            if m.held is not None:
                if m.held != act.object or m.tool_T_object is None:
                    errors.append(f"{tag}: {m.kind} carries {m.held!r} without its pose in the gripper")
                    continue
                held = Held(held_shapes[(k, j)], np.array(m.tool_T_object))
                for i, expect in ((0, where[act.object]), (-1, np.array(act.to_pose))):
                    at = robot.tool_pose(P[i][None])[0] @ held.tool_T_object
                    off = _same_place(shape, at, expect, 1e-3)
                    if off is not None:
                        target = "its placement at the start" if i == 0 else "to_pose at the end"
                        errors.append(f"{tag}: the carried object is {off:.4f} m away from (or turned against) "
                                      f"{target}")
            free = motion.path_segments_free(P, others, held)
            if not free.all():
                i = int(np.argmin(free))
                where_bad = f"at waypoint {i}" if len(P) == 1 else f"between waypoints {i} and {i + 1} of {len(P)}"
                errors.append(f"{tag}: {m.kind} is not free {where_bad} (continuous-time, safety margin "
                              f"{plan.safety_margin} m)")
            prev = P[-1]
            if m.held is not None:
                where[act.object] = np.array(act.to_pose)
    for n, T in where.items():
        if _same_place(shapes[n], T, goal[n], 1e-6) is not None:
            errors.append(f"object {n} does not end at its goal")
    return errors
