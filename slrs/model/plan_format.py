"""The plan file format: a solved rearrangement as one self-contained JSON document, read and validated.

The file holds everything another tool needs to replay and check the plan
without slrs' scene or roadmap: the static obstacles, the objects with their
shapes and placed poses, the robot (URDF, base pose, joint order), and every
action's motions as dense joint paths with the carried object's pose in the
gripper frame and its shape as collision-checked. `slrs.rearrange.plan_file`
writes it; `slrs.validity.plan_check.check_plan` replays it from its own contents.

Version 3 (written now) carries what an independent checker needs besides the
motions: the robot's home configuration, the URDF by package URI or by a path
relative to the plan file plus its sha256, the self-collision link pairs the planner
exempts, the surfaces objects stand on (a carried object may rest on them), the
safety margin, and each object's placed yaw. Version 2 gave every object a `shape`
and full poses, put statics that are not boxes in `static_obstacles`, and gave each
carrying motion its `held_shape`; version 1 files (identical upright cylinders, one
top-level `held` cylinder) still load and replay, checked for contact only.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

from slrs.core.errors import SlrsError
from slrs.geometry.shapes import Box, Cylinder, Placed, Shape, ShapeError, shape_from_dict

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
    # Every actuated joint off the chain to tool_link and the value it was held at (gripper fingers, mimic
    # joints included): absent or {} when the URDF has none.
    held_joints: dict[str, float] | None = None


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


def urdf_sha256(path: str | Path) -> str:
    """sha256 (hex) of a URDF file's bytes, as a plan file records it."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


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
    plan_shapes(plan, where)
    return plan


def plan_shapes(plan: PlanFile, where: str) -> tuple[list[Placed], dict[str, Shape], dict[tuple[int, int], Shape]]:
    """Statics, object shapes and held shapes of a validated plan, built (and so checked) once."""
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


