"""Writing plan files: a solved plan (`slrs.Plan`) as the JSON document of `slrs.model.plan_format`, and as a
ROS JointTrajectory-shaped object.

`plan_trajectory` turns a plan into `joint_names` and `points` with `positions` and `time_from_start`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from slrs.geometry.shapes import Box, Cylinder, pose_yaw
from slrs.model.plan_format import FORMAT, VERSION, PlanFileError, urdf_sha256
from slrs.rearrange.events import Plan, Stats
from slrs.validity.collision import CollisionChecker
from slrs.workspace import Workspace


def _pose(centre: np.ndarray) -> list[list[float]]:
    T = np.eye(4)
    T[:3, 3] = centre
    return T.tolist()


def _urdf_reference(ws: Workspace, base_dir: Path | None) -> str:
    """The scene's URDF as a plan file names it: its package:// URI, else a path relative to base_dir
    (the plan file's folder; absolute when there is none)."""
    uri = ws.scene.spec.robot.urdf
    if uri.startswith("package://"):
        return uri
    path = Path(ws.scene.urdf_path).resolve()
    if base_dir is None:
        return str(path)
    return Path(os.path.relpath(path, Path(base_dir).resolve())).as_posix()


def exempt_link_pairs(checker: CollisionChecker) -> list[list[str]]:
    """Link pairs the checker never tests for self-contact (same or adjacent frames, SRDF-disabled, or
    touching at home), each sorted, in order."""
    names = checker.body_names
    checked = {frozenset((names[a], names[b])) for a, b in checker.self_pairs}
    out = set()
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            pair = frozenset((names[i], names[j]))
            if len(pair) == 2 and pair not in checked:
                out.add(tuple(sorted(pair)))
    return [list(p) for p in sorted(out)]


def plan_to_dict(ws: Workspace, plan: Plan, stats: Stats, base_dir: str | Path | None = None) -> dict[str, Any]:
    """The plan file's JSON object (version 3). `base_dir`: the folder the file goes to (the URDF is named
    relative to it unless it is a package:// URI)."""
    problem, scene = plan.problem, ws.scene
    pname = [p.name for p in scene.placements]
    gripper = [n for n, ex in zip(ws.checker.body_names, ws.checker.held_excluded) if ex]

    def pose(i: int, p: int) -> list[list[float]]:
        return scene.object_pose(p, problem.shapes[i]).tolist()

    actions = []
    for act in plan.actions:
        held = ws.held_of(act.pick_grasp)
        motions = [{"kind": m.kind, "held": m.held,
                    "tool_T_object": held.tool_T_object.tolist() if m.held else None,
                    "held_shape": held.shape.to_dict() if m.held else None,
                    "path": m.path.tolist()} for m in act.motions]
        actions.append({"object": problem.names[act.obj], "from": pname[act.from_p], "to": pname[act.to_p],
                        "from_pose": pose(act.obj, act.from_p), "to_pose": pose(act.obj, act.to_p),
                        "motions": motions})
    objects = []
    for i, (n, s, g) in enumerate(zip(problem.names, problem.start, problem.goal)):
        shape = scene.shapes[problem.shapes[i]]
        o: dict[str, Any] = {"name": n, "shape": shape.to_dict()}
        if isinstance(shape, Cylinder):
            o.update(radius=shape.radius, height=shape.height)
        o.update(start=pname[s], goal=pname[g], start_pose=pose(i, s), goal_pose=pose(i, g),
                 start_yaw=pose_yaw(np.array(pose(i, s))), goal_yaw=pose_yaw(np.array(pose(i, g))))
        objects.append(o)
    boxes = [(b, b.shape) for b in scene.statics if isinstance(b.shape, Box)]
    others = [b for b in scene.statics if not isinstance(b.shape, Box)]
    return {
        "format": FORMAT, "version": VERSION, "scene": scene.name, "algorithm": plan.algorithm,
        "units": {"length": "m", "angle": "rad"},
        "resolution": ws.roadmap.resolution,
        "safety_margin": ws.motion.margin,
        "support_surfaces": sorted(ws.motion.supports),
        "robot": {"urdf": _urdf_reference(ws, None if base_dir is None else Path(base_dir)),
                  "urdf_sha256": urdf_sha256(ws.robot.urdf_path), "base_pose": scene.base_pose.tolist(),
                  "joint_names": list(ws.robot.joint_names), "tool_link": scene.spec.robot.tool_link,
                  "gripper_links": gripper, "home": ws.home.tolist(), "exempt_pairs": exempt_link_pairs(ws.checker),
                  "held_joints": dict(ws.robot.held_joints)},
        "static_boxes": [{"name": b.name, "size": list(box.size), "pose": box.geometry_pose(b.pose).tolist()}
                         for b, box in boxes],
        "static_obstacles": [{"name": b.name, "shape": b.shape.to_dict(), "pose": b.pose.tolist()} for b in others],
        "objects": objects,
        "actions": actions,
        "stats": stats.to_dict(),
    }


def save_plan(path: str | Path, ws: Workspace, plan: Plan, stats: Stats) -> Path:
    """Write the plan file (JSON); returns its path."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(plan_to_dict(ws, plan, stats, path.parent)))
    except OSError as e:
        raise PlanFileError(f"{path}: cannot write the plan file ({e.strerror})") from None
    return path


def plan_trajectory(data: dict[str, Any], joint_speed: float = 0.5) -> dict[str, Any]:
    """A plan file's JSON object as a ROS JointTrajectory-shaped object: `joint_names`, and `points` with
    `positions` (rad) and `time_from_start` ({"sec", "nanosec"}), every waypoint of every motion in order
    (a motion's first waypoint, where the previous one ended, once). Times: no joint faster than
    `joint_speed` rad/s between waypoints. `motions` says which points belong to which motion."""
    if not (np.isfinite(joint_speed) and joint_speed > 0):
        raise PlanFileError(f"joint speed must be a positive number of rad/s, got {joint_speed!r}")
    points: list[list[float]] = []
    motions = []
    for k, act in enumerate(data["actions"]):
        for m in act["motions"]:
            path = [list(map(float, q)) for q in m["path"]]
            if points and np.max(np.abs(np.array(path[0]) - np.array(points[-1]))) <= 1e-12:
                path = path[1:]
            first = len(points)
            points += path
            motions.append({"action": k, "object": act["object"], "kind": m["kind"], "held": m["held"],
                            "first_point": first, "last_point": len(points) - 1})
    t, out = 0.0, []
    for i, q in enumerate(points):
        if i:
            t += float(np.max(np.abs(np.array(q) - np.array(points[i - 1])))) / joint_speed
        sec = int(np.floor(t))
        out.append({"positions": q, "time_from_start": {"sec": sec, "nanosec": int(round((t - sec) * 1e9))}})
    return {"joint_names": list(data["robot"]["joint_names"]), "points": out, "motions": motions}


def save_trajectory(path: str | Path, data: dict[str, Any], joint_speed: float = 0.5) -> Path:
    """Write a trajectory as JSON; returns the path. `data`: a plan file's JSON object (written as
    `plan_trajectory(data, joint_speed)`) or a trajectory already made (one with `points`, such as
    slrs.rearrange.timing.timed_trajectory's)."""
    path = Path(path)
    traj = data if "points" in data else plan_trajectory(data, joint_speed)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(traj))
    except OSError as e:
        raise PlanFileError(f"{path}: cannot write the trajectory file ({e.strerror})") from None
    return path
