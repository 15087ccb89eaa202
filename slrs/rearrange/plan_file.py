"""Plan files: a solved rearrangement as one self-contained JSON document, and `slrs plan`.

The file holds everything another tool needs to replay and check the plan
without slrs' scene or roadmap: the static obstacles, the objects with their
shapes and placed poses, the robot (URDF, base pose, joint order), and every
action's motions as dense joint paths with the carried object's pose in the
gripper frame and its shape as collision-checked. `check_plan` replays a loaded
file from its own contents only (robot from the URDF, shapes and poses from the
file) and reports every collision or inconsistency it finds, in continuous time: every
straight motion between waypoints, keeping the file's safety margin.

Version 3 (written now) carries what an independent checker needs besides the
motions: the robot's home configuration, the URDF by package URI or by a path
relative to the plan file plus its sha256, the self-collision link pairs the planner
exempts, the surfaces objects stand on (a carried object may rest on them), the
safety margin, and each object's placed yaw. Version 2 gave every object a `shape`
and full poses, put statics that are not boxes in `static_obstacles`, and gave each
carrying motion its `held_shape`; version 1 files (identical upright cylinders, one
top-level `held` cylinder) still load and replay, checked for contact only.
`plan_trajectory` turns a plan into a ROS JointTrajectory-shaped object
(`joint_names`, `points` with `positions` and `time_from_start`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

from slrs.core.errors import SlrsError
from slrs.rearrange.events import Failed, Plan, Solved, Stats
from slrs.rearrange.registry import needs_spite
from slrs.workspace import Workspace

FORMAT = "slrs-plan"
VERSION = 3

Matrix4 = Annotated[list[Annotated[list[float], Field(min_length=4, max_length=4)]], Field(min_length=4, max_length=4)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
ShapeDict = dict[str, Any]  # {"type": ..., parameters}: see slrs.geometry.shapes


class PlanFileError(SlrsError):
    """A plan file that cannot be read; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class RobotEntry(_Strict):
    urdf: str  # version 3: a package:// URI or a path relative to the plan file (older: any path)
    urdf_sha256: str | None = Field(default=None, pattern="^[0-9a-f]{64}$")  # version 3
    base_pose: Matrix4
    joint_names: list[str] = Field(min_length=1, max_length=64)
    tool_link: str
    gripper_links: list[str]  # links allowed to touch the carried object
    home: list[float] | None = None  # version 3: where the arm starts and the plan's first motion begins
    exempt_pairs: list[Annotated[list[str], Field(min_length=2, max_length=2)]] | None = None  # version 3


class BoxEntry(_Strict):
    name: str
    size: Vec3
    pose: Matrix4


class ObstacleEntry(_Strict):
    name: str
    shape: ShapeDict
    pose: Matrix4


class ObjectEntry(_Strict):
    name: str
    shape: ShapeDict | None = None  # version 2
    radius: float | None = Field(default=None, gt=0)  # version 1 (and version 2 cylinders, for old readers)
    height: float | None = Field(default=None, gt=0)
    start: str
    goal: str
    start_pose: Matrix4
    goal_pose: Matrix4
    start_yaw: float | None = None  # version 3: the placed yaw (rad) about the vertical, as in the pose
    goal_yaw: float | None = None


class HeldEntry(_Strict):
    radius: float = Field(gt=0)
    height: float = Field(gt=0)  # the carried cylinder as collision-checked (see README: support clearance)


class MotionEntry(_Strict):
    kind: Literal["transit", "transfer", "retreat"]
    held: str | None
    tool_T_object: Matrix4 | None
    held_shape: ShapeDict | None = None  # version 2: the carried shape as collision-checked
    path: list[list[float]] = Field(min_length=1)


class ActionEntry(_Strict):
    object: str
    from_: str = Field(alias="from")
    to: str
    from_pose: Matrix4
    to_pose: Matrix4
    motions: list[MotionEntry]

    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class PlanFile(_Strict):
    format: Literal["slrs-plan"]
    version: Literal[1, 2, 3]
    scene: str
    algorithm: str
    units: dict[str, str]
    resolution: float = Field(gt=0)
    safety_margin: float = Field(default=0.0, ge=0, le=0.05)  # version 3 (older files: contact only)
    support_surfaces: list[str] | None = None  # version 3: statics objects stand on (a carried one may rest there)
    robot: RobotEntry
    static_boxes: list[BoxEntry]
    static_obstacles: list[ObstacleEntry] = []
    objects: list[ObjectEntry]
    held: HeldEntry | None = None  # version 1
    actions: list[ActionEntry]
    stats: dict
    _base_dir: Path | None = PrivateAttr(default=None)  # the folder load_plan read the file from

    @property
    def base_dir(self) -> Path | None:
        """The folder the file was read from (a relative URDF path is taken from there), if known."""
        return self._base_dir

    @model_validator(mode="after")
    def _versioned(self) -> PlanFile:
        dof = len(self.robot.joint_names)
        for k, a in enumerate(self.actions):
            for j, m in enumerate(a.motions):
                for i, q in enumerate(m.path):
                    if len(q) != dof:
                        raise ValueError(f"actions.{k}.motions.{j}.path.{i}: {len(q)} joint values for "
                                         f"{dof} joints")
        if self.version == 3:
            r = self.robot
            if r.home is None or r.urdf_sha256 is None or r.exempt_pairs is None or self.support_surfaces is None:
                raise ValueError("version 3 needs robot.home, robot.urdf_sha256, robot.exempt_pairs and "
                                 "support_surfaces")
            if len(r.home) != dof:
                raise ValueError(f"robot.home: {len(r.home)} joint values for {dof} joints")
        if self.version == 1:
            if self.held is None:
                raise ValueError("version 1 needs 'held' (radius, height)")
            for o in self.objects:
                if o.radius is None or o.height is None:
                    raise ValueError(f"version 1: object {o.name!r} needs radius and height")
        else:
            for o in self.objects:
                if o.shape is None:
                    raise ValueError(f"object {o.name!r} has no shape")
            for a in self.actions:
                for m in a.motions:
                    if m.held is not None and m.held_shape is None:
                        raise ValueError(f"action {a.object!r}: the {m.kind} carries {m.held!r} without held_shape")
        return self


def _pose(centre: np.ndarray) -> list[list[float]]:
    T = np.eye(4)
    T[:3, 3] = centre
    return T.tolist()


def urdf_sha256(path: str | Path) -> str:
    """sha256 (hex) of a URDF file's bytes, as a plan file records it."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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


def exempt_link_pairs(checker) -> list[list[str]]:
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


def plan_to_dict(ws: Workspace, plan: Plan, stats: Stats, base_dir: str | Path | None = None) -> dict:
    """The plan file's JSON object (version 3). `base_dir`: the folder the file goes to (the URDF is named
    relative to it unless it is a package:// URI)."""
    from slrs.geometry.shapes import Box, Cylinder, pose_yaw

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
                  "gripper_links": gripper, "home": ws.home.tolist(), "exempt_pairs": exempt_link_pairs(ws.checker)},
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


def parse_plan(data: dict, where: str = "<plan>") -> PlanFile:
    """Validate a plan file's JSON object (shapes included)."""
    try:
        plan = PlanFile.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(x) for x in err["loc"]) or "(top level)"
        value = "" if isinstance(err.get("input"), (dict, list)) else f", value {str(err.get('input'))[:60]!r}"
        msg = " ".join(str(err["msg"]).split())
        raise PlanFileError(f"{where}: field {loc}: {msg}{value} ({len(e.errors())} problem(s))") from None
    _shapes(plan, where)
    return plan


def _shapes(plan: PlanFile, where: str):
    """Statics, object shapes and held shapes of a validated plan, built (and so checked) once."""
    from slrs.geometry.shapes import Box, Cylinder, Placed, Shape, ShapeError, shape_from_dict

    try:
        statics = [Placed(Box((b.size[0], b.size[1], b.size[2])), np.array(b.pose), b.name) for b in plan.static_boxes]
        statics += [Placed(shape_from_dict(b.shape, where, f"static_obstacles.{i}.shape"), np.array(b.pose), b.name)
                    for i, b in enumerate(plan.static_obstacles)]
        objects: dict[str, Shape] = {}
        for i, o in enumerate(plan.objects):
            if plan.version == 1:
                assert o.radius is not None and o.height is not None  # PlanFile._versioned checked them
                objects[o.name] = Cylinder(float(o.radius), float(o.height))
            else:
                objects[o.name] = shape_from_dict(o.shape, where, f"objects.{i}.shape", movable=True)
        held: dict[tuple[int, int], Shape] = {}
        for k, a in enumerate(plan.actions):
            for j, m in enumerate(a.motions):
                if m.held is None:
                    continue
                if plan.version == 1:
                    assert plan.held is not None  # PlanFile._versioned checked it
                    held[(k, j)] = Cylinder(plan.held.radius, plan.held.height)
                else:
                    held[(k, j)] = shape_from_dict(m.held_shape, where, f"actions.{k}.motions.{j}.held_shape",
                                                   movable=True)
    except ShapeError as e:
        raise PlanFileError(str(e)) from None
    return statics, objects, held


MAX_PLAN_BYTES = 200_000_000


def load_plan(path: str | Path) -> PlanFile:
    """Read and validate a plan file."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            raw = f.read(MAX_PLAN_BYTES + 1)
    except OSError as e:
        raise PlanFileError(f"{path}: cannot read the plan file ({e.strerror})") from None
    if len(raw) > MAX_PLAN_BYTES:
        raise PlanFileError(f"{path}: larger than a plan file can be ({MAX_PLAN_BYTES} bytes)")
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise PlanFileError(f"{path}: not a UTF-8 text file "
                            f"(byte {e.object[e.start]:#04x} at offset {e.start})") from None
    except json.JSONDecodeError as e:
        raise PlanFileError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    except RecursionError:
        raise PlanFileError(f"{path}: nested deeper than a plan file can be") from None
    if not isinstance(data, dict):
        raise PlanFileError(f"{path}: (top level): a JSON object expected, not {type(data).__name__}")
    plan = parse_plan(data, str(path))
    plan._base_dir = path.parent
    return plan


def _same_place(shape, a: np.ndarray, b: np.ndarray, tol: float) -> float | None:
    """None if `shape` at poses a and b fills the same space (up to its symmetry about its axis), else the offset (m).

    tol bounds the distance (m) and, in radians, the tilt and turn.
    """
    from slrs.geometry.shapes import pose_yaw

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
    from slrs.model.robot import RobotError, resolve_uri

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
    from slrs.geometry.shapes import Placed
    from slrs.model.robot import RobotError, load_robot
    from slrs.validity.collision import CollisionChecker, Held
    from slrs.validity.continuous import MotionChecker

    r = plan.robot
    folder = Path(base_dir) if base_dir is not None else plan.base_dir
    urdf, problem = _robot_file(plan, folder)
    if urdf is None:
        return [problem or "robot.urdf: not found"]
    try:
        robot = load_robot(urdf, r.tool_link, np.array(r.base_pose))
    except RobotError as e:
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
    statics, shapes, held_shapes = _shapes(plan, "<plan>")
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


def plan_trajectory(data: dict, joint_speed: float = 0.5) -> dict:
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


def save_trajectory(path: str | Path, data: dict, joint_speed: float = 0.5) -> Path:
    """Write `plan_trajectory(data)` as JSON; returns the path."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(plan_trajectory(data, joint_speed)))
    except OSError as e:
        raise PlanFileError(f"{path}: cannot write the trajectory file ({e.strerror})") from None
    return path


# -- the `slrs plan` command --------------------------------------------------------------------


def _problem(ws: Workspace, args: argparse.Namespace):
    from slrs.rearrange.problem import (
        ProblemError,
        problem_from_names,
        problem_from_scene,
        random_problem,
    )

    if args.start is not None or args.goal is not None:
        if args.start is None or args.goal is None:
            raise ProblemError("--start and --goal must be given together")
        if args.objects is not None and args.objects != len(args.start):
            raise ProblemError(f"--objects {args.objects} does not match the {len(args.start)} --start placements")
        return problem_from_names(ws, args.start, args.goal)
    if args.seed is not None:
        n = args.objects if args.objects is not None else len(ws.scene.object_names) or 3
        return random_problem(ws, n, args.seed)
    return problem_from_scene(ws)


def _summary(plan: Plan) -> list[dict]:
    pname = plan.problem.scene.placement_names()
    return [{"object": plan.problem.names[a.obj], "from": pname[a.from_p], "to": pname[a.to_p],
             "waypoints": {m.kind: len(m.path) for m in a.motions}} for a in plan.actions]


def _print_stats(s: Stats) -> None:
    print(f"  reachability prunes {s.reachability_prunes}, motion prunes {s.motion_prunes}, "
          f"perturbations {s.perturbations}")
    print(f"  motion validations (exact edge checks) {s.motion_validations}, roadmap queries {s.roadmap_queries}, "
          f"expansions {s.expansions}, tree nodes {s.nodes}")
    print(f"  time {s.total_s:.2f} s (search {s.search_s:.2f} s, motion validation {s.motion_s:.2f} s)")
    print(f"  strategy {s.strategy}, reachability {s.reachability}; lower bound {s.lower_bound} actions "
          f"({s.objects_to_move} objects to move)")


def cmd_plan(args: argparse.Namespace) -> int:
    """`slrs plan`: solve one problem, print the plan and statistics, optionally write the plan file.

    Exit 0 with a plan, 1 without one (out of budget), 2 for bad input.
    """
    from slrs.core.progress import TqdmProgress
    from slrs.rearrange.solver import Solver
    from slrs.workspace import load_workspace

    progress = TqdmProgress(disable=args.json)
    ws = load_workspace(args.scene, progress=progress)
    problem = _problem(ws, args)
    spite = None
    strategy = getattr(args, "strategy", "random")
    if needs_spite(args.algorithm, strategy):
        from slrs.spite.labels import Spite

        spite = Spite.build(ws, progress=progress)
    solver = Solver(ws, problem, args.algorithm, args.budget, seed=args.seed or 0, spite=spite,
                    strategy=strategy, reachability=getattr(args, "reachability", None))
    end = solver.run()
    out = None
    trajectory = None
    if isinstance(end, Solved):
        folder = Path(args.out).parent if args.out else None
        data = plan_to_dict(ws, end.plan, end.stats, folder)
        replay = check_plan(parse_plan(data), base_dir=folder)
        if replay:
            end = Failed("the plan failed the replay check: " + "; ".join(replay[:3]), end.stats, end.t)
        else:
            if args.out:
                out = save_plan(args.out, ws, end.plan, end.stats)
            if getattr(args, "trajectory", None):
                trajectory = save_trajectory(args.trajectory, data, getattr(args, "joint_speed", 0.5))
    solved = isinstance(end, Solved)
    if args.json:
        print(json.dumps({"solved": solved, "reason": "" if isinstance(end, Solved) else end.reason,
                          "problem": problem.to_dict(), "algorithm": args.algorithm, "stats": end.stats.to_dict(),
                          "actions": _summary(end.plan) if isinstance(end, Solved) else [],
                          "out": str(out) if out else None,
                          "trajectory": str(trajectory) if trajectory else None}))
        return 0 if solved else 1
    print(f"{args.algorithm.upper()} ({strategy}) on {ws.scene.name}: {problem.describe()}")
    if isinstance(end, Solved):
        print(f"plan with {len(end.plan.actions)} actions:")
        for i, a in enumerate(_summary(end.plan), 1):
            wp = ", ".join(f"{k} {v}" for k, v in a["waypoints"].items())
            print(f"  {i}. {a['object']}: {a['from']} -> {a['to']}  (waypoints: {wp})")
    else:
        print(f"no plan: {end.reason}")
    _print_stats(end.stats)
    if out:
        print(f"plan written to {out} (replayed free in continuous time, safety margin {ws.motion.margin} m)")
    if trajectory:
        print(f"joint trajectory written to {trajectory}")
    return 0 if solved else 1
