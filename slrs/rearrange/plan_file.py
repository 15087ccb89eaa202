"""Plan files: a solved rearrangement as one self-contained JSON document, and `slrs plan`.

The file holds everything another tool needs to replay and check the plan
without slrs' scene or roadmap: the static boxes, the objects, the robot (URDF,
base pose, joint order), and every action's motions as dense joint paths with
the carried object's pose in the gripper frame. `check_plan` replays a loaded
file from its own contents only (robot from the URDF, boxes and cylinders from
the file) and reports every collision or inconsistency it finds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from slrs.core.errors import SlrsError
from slrs.rearrange.events import Failed, Plan, Solved, Stats
from slrs.roadmap.workspace import Workspace

FORMAT = "slrs-plan"
VERSION = 1

Matrix4 = Annotated[list[Annotated[list[float], Field(min_length=4, max_length=4)]], Field(min_length=4, max_length=4)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class PlanFileError(SlrsError):
    """A plan file that cannot be read; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RobotEntry(_Strict):
    urdf: str
    base_pose: Matrix4
    joint_names: list[str]
    tool_link: str
    gripper_links: list[str]  # links allowed to touch the carried object


class BoxEntry(_Strict):
    name: str
    size: Vec3
    pose: Matrix4


class ObjectEntry(_Strict):
    name: str
    radius: float = Field(gt=0)
    height: float = Field(gt=0)
    start: str
    goal: str
    start_pose: Matrix4
    goal_pose: Matrix4


class HeldEntry(_Strict):
    radius: float = Field(gt=0)
    height: float = Field(gt=0)  # the carried cylinder as collision-checked (see README: support clearance)


class MotionEntry(_Strict):
    kind: Literal["transit", "transfer", "retreat"]
    held: str | None
    tool_T_object: Matrix4 | None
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
    version: Literal[1]
    scene: str
    algorithm: str
    units: dict[str, str]
    resolution: float = Field(gt=0)
    robot: RobotEntry
    static_boxes: list[BoxEntry]
    objects: list[ObjectEntry]
    held: HeldEntry
    actions: list[ActionEntry]
    stats: dict


def _pose(centre: np.ndarray) -> list[list[float]]:
    T = np.eye(4)
    T[:3, 3] = centre
    return T.tolist()


def plan_to_dict(ws: Workspace, plan: Plan, stats: Stats) -> dict:
    """The plan file's JSON object."""
    problem, scene = plan.problem, ws.scene
    C = scene.object_centres()
    pname = [p.name for p in scene.placements]
    gripper = [n for n, ex in zip(ws.checker.body_names, ws.checker.held_excluded) if ex]
    actions = []
    for act in plan.actions:
        motions = [{"kind": m.kind, "held": m.held,
                    "tool_T_object": ws.held.tool_T_object.tolist() if m.held else None,
                    "path": m.path.tolist()} for m in act.motions]
        actions.append({"object": problem.names[act.obj], "from": pname[act.from_p], "to": pname[act.to_p],
                        "from_pose": _pose(C[act.from_p]), "to_pose": _pose(C[act.to_p]), "motions": motions})
    return {
        "format": FORMAT, "version": VERSION, "scene": scene.name, "algorithm": plan.algorithm,
        "units": {"length": "m", "angle": "rad"},
        "resolution": ws.roadmap.resolution,
        "robot": {"urdf": str(ws.robot.urdf_path), "base_pose": scene.base_pose.tolist(),
                  "joint_names": list(ws.robot.joint_names), "tool_link": scene.spec.robot.tool_link,
                  "gripper_links": gripper},
        "static_boxes": [{"name": b.name, "size": np.asarray(b.size).tolist(), "pose": b.pose.tolist()}
                         for b in scene.shelf_boxes],
        "objects": [{"name": n, "radius": scene.cylinder.radius, "height": scene.cylinder.height,
                     "start": pname[s], "goal": pname[g], "start_pose": _pose(C[s]), "goal_pose": _pose(C[g])}
                    for n, s, g in zip(problem.names, problem.start, problem.goal)],
        "held": {"radius": ws.held.cylinder.radius, "height": ws.held.cylinder.height},
        "actions": actions,
        "stats": stats.to_dict(),
    }


def save_plan(path: str | Path, ws: Workspace, plan: Plan, stats: Stats) -> Path:
    """Write the plan file (JSON); returns its path."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(plan_to_dict(ws, plan, stats)))
    except OSError as e:
        raise PlanFileError(f"{path}: cannot write the plan file ({e.strerror})") from None
    return path


def parse_plan(data: dict, where: str = "<plan>") -> PlanFile:
    """Validate a plan file's JSON object."""
    try:
        return PlanFile.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(x) for x in err["loc"]) or "(top level)"
        raise PlanFileError(f"{where}: field {loc}: {err['msg']} ({len(e.errors())} problem(s))") from None


def load_plan(path: str | Path) -> PlanFile:
    """Read and validate a plan file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as e:
        raise PlanFileError(f"{path}: cannot read the plan file ({e.strerror})") from None
    except json.JSONDecodeError as e:
        raise PlanFileError(f"{path}: not valid JSON ({e.msg} at line {e.lineno})") from None
    return parse_plan(data, str(path))


def check_plan(plan: PlanFile, tolerance: float = 1e-6) -> list[str]:
    """Replay a plan file from its own contents; a list of problems (empty: collision-free and consistent).

    Checks every waypoint against the boxes, the arm itself and the objects standing at that
    step (the carried one in the gripper), that waypoints are at most `resolution` apart and
    continuous, and that each transfer picks the object where it stands and puts it at `to`.
    """
    from slrs.geometry.shapes import Box, Cylinder
    from slrs.model.robot import RobotError, load_robot
    from slrs.validity.collision import CollisionChecker, Held

    r = plan.robot
    try:
        robot = load_robot(Path(r.urdf), r.tool_link, np.array(r.base_pose))
    except RobotError as e:
        return [f"robot: {e}"]
    if list(robot.joint_names) != r.joint_names:
        return [f"robot: joint names {r.joint_names} do not match the URDF's {list(robot.joint_names)}"]
    if not plan.objects:
        return ["the plan has no objects"]
    boxes = [Box(b.name, np.array(b.size), np.array(b.pose)) for b in plan.static_boxes]
    cyl = Cylinder(plan.objects[0].radius, plan.objects[0].height)
    checker = CollisionChecker(robot, boxes, cyl, r.gripper_links)
    held_cyl = Cylinder(plan.held.radius, plan.held.height)
    where = {o.name: np.array(o.start_pose)[:3, 3] for o in plan.objects}
    goal = {o.name: np.array(o.goal_pose)[:3, 3] for o in plan.objects}
    errors: list[str] = []
    prev = None
    for k, act in enumerate(plan.actions):
        tag = f"action {k + 1} ({act.object} {act.from_} -> {act.to})"
        if act.object not in where:
            errors.append(f"{tag}: unknown object")
            continue
        if np.linalg.norm(where[act.object] - np.array(act.from_pose)[:3, 3]) > 1e-6:
            errors.append(f"{tag}: the object is not standing at from_pose")
        for m in act.motions:
            P = np.array(m.path, dtype=float)
            if P.ndim != 2 or P.shape[1] != robot.dof:
                errors.append(f"{tag}: {m.kind} path is not a list of {robot.dof}-joint configurations")
                continue
            if prev is not None and np.max(np.abs(P[0] - prev)) > tolerance:
                errors.append(f"{tag}: {m.kind} does not start where the previous motion ended")
            if len(P) > 1 and np.max(np.abs(np.diff(P, axis=0))) > plan.resolution + tolerance:
                errors.append(f"{tag}: {m.kind} has waypoints more than {plan.resolution} rad apart")
            held = None
            others = [c for n, c in where.items() if n != (m.held or "")]
            if m.held is not None:
                if m.held != act.object or m.tool_T_object is None:
                    errors.append(f"{tag}: {m.kind} carries {m.held!r} without its pose in the gripper")
                    continue
                held = Held(held_cyl, np.array(m.tool_T_object))
                for i, expect in ((0, where[act.object]), (-1, np.array(act.to_pose)[:3, 3])):
                    at = (robot.tool_pose(P[i][None])[0] @ held.tool_T_object)[:3, 3]
                    if np.linalg.norm(at - expect) > 1e-3:
                        errors.append(f"{tag}: the carried object is {np.linalg.norm(at - expect):.4f} m away from "
                                      f"{'its placement' if i == 0 else 'to_pose'} at the {'start' if i == 0 else 'end'}")
            objects = np.array(others).reshape(-1, 3)
            free = checker.configs_free(P, objects, held)
            if not free.all():
                errors.append(f"{tag}: {m.kind} collides at waypoint {int(np.argmin(free))} of {len(P)}")
            prev = P[-1]
            if m.held is not None:
                where[act.object] = np.array(act.to_pose)[:3, 3]
    for n, c in where.items():
        if np.linalg.norm(c - goal[n]) > 1e-6:
            errors.append(f"object {n} does not end at its goal")
    return errors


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


def cmd_plan(args: argparse.Namespace) -> int:
    """`slrs plan`: solve one problem, print the plan and statistics, optionally write the plan file.

    Exit 0 with a plan, 1 without one (out of budget), 2 for bad input.
    """
    from slrs.core.progress import TqdmProgress
    from slrs.rearrange.solver import Solver
    from slrs.roadmap.workspace import load_workspace

    progress = TqdmProgress(disable=args.json)
    ws = load_workspace(args.scene, progress=progress)
    problem = _problem(ws, args)
    spite = None
    if args.algorithm == "slrs":
        from slrs.spite.labels import Spite

        spite = Spite.build(ws, progress=progress)
    solver = Solver(ws, problem, args.algorithm, args.budget, seed=args.seed or 0, spite=spite)
    end = solver.run()
    out = None
    if isinstance(end, Solved):
        data = plan_to_dict(ws, end.plan, end.stats)
        replay = check_plan(parse_plan(data))
        if replay:
            end = Failed("the plan failed the replay check: " + "; ".join(replay[:3]), end.stats, end.t)
        elif args.out:
            out = save_plan(args.out, ws, end.plan, end.stats)
    solved = isinstance(end, Solved)
    if args.json:
        print(json.dumps({"solved": solved, "reason": "" if solved else end.reason, "problem": problem.to_dict(),
                          "algorithm": args.algorithm, "stats": end.stats.to_dict(),
                          "actions": _summary(end.plan) if solved else [], "out": str(out) if out else None}))
        return 0 if solved else 1
    print(f"{args.algorithm.upper()} on {ws.scene.name}: {problem.describe()}")
    if solved:
        print(f"plan with {len(end.plan.actions)} actions:")
        for i, a in enumerate(_summary(end.plan), 1):
            wp = ", ".join(f"{k} {v}" for k, v in a["waypoints"].items())
            print(f"  {i}. {a['object']}: {a['from']} -> {a['to']}  (waypoints: {wp})")
    else:
        print(f"no plan: {end.reason}")
    _print_stats(end.stats)
    if out:
        print(f"plan written to {out} (replayed collision-free)")
    return 0 if solved else 1
