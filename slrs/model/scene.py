"""Scene files: the robot, the shelf, the placements, the objects and their shapes, static obstacles, planner settings.

A scene is a TOML file validated by pydantic (slrs.model.scene_spec); every
error names the file, the field and the offending value. `load_scene` returns a
plain `Scene` with the derived geometry (shelf boxes, obstacles, placements and
object shapes) computed once. Static obstacles, and the movable objects with their
start placements, may also come from a MoveIt planning-scene YAML file
(slrs.model.moveit). The shelf is generated from [shelf]; a file with no [shelf]
gets the default shelf only when it has no obstacles at all (see SceneSpec.shelf_used). The shelf's boxes
come from slrs.model.shelf, the placements from slrs.model.placements.
"""

from __future__ import annotations

import hashlib
import importlib.resources
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w
from pydantic import ValidationError

from slrs.core.errors import SlrsError
from slrs.core.files import read_bounded
from slrs.geometry.shapes import (
    Cylinder,
    Placed,
    Shape,
    ShapeError,
    shape_from_dict,
)
from slrs.geometry.transforms import transform
from slrs.model.moveit import Movable, as_movable, chosen_ids, planning_scene_objects, read_planning_scene
from slrs.model.placements import Placement, placement_name, scene_placements, shape_field
from slrs.model.robot import RobotError, resolve_uri
from slrs.model.scene_spec import (
    DEFAULT_SHAPE,
    PLACEMENT_RE,
    GridSpec,
    MoveItSpec,
    ObjectsSpec,
    ObstacleSpec,
    PlacementSpec,
    PlannerSpec,
    RobotSpec,
    SceneError,
    SceneSpec,
    ShapeSpec,
    ShelfSpec,
)
from slrs.model.scene_text import MAX_SCENE_BYTES, parse_scene_toml
from slrs.model.shelf import need_shelf, shelf_boxes, shelf_frame

__all__ = [
    "DEFAULT_SCENE", "PLACEMENT_RE", "SCENES_DIR", "GridSpec", "MoveItSpec", "ObjectsSpec", "ObstacleSpec",
    "Placement", "PlacementSpec", "PlannerSpec", "RobotSpec", "Scene", "SceneError", "SceneSpec", "ShapeSpec",
    "ShelfSpec", "bundled_scene_names", "load_scene", "placement_name", "scene_from_bytes", "scene_from_dict",
    "scene_path", "scene_to_toml",
]

def _bundled_scenes_dir() -> Path:
    """The bundled scenes: the top-level scenes/ folder, installed as the data package `slrs.scenes`.

    Found through importlib.resources, so a checkout, an editable install and a wheel all work. pip
    unpacks wheels, so this is a real folder (relative paths inside scene files resolve against it).
    """
    try:
        return Path(str(importlib.resources.files("slrs.scenes")))
    except ModuleNotFoundError:  # an install made before scenes/ became package data
        raise SlrsError("slrs is installed without its bundled scenes (no package slrs.scenes): "
                        "reinstall it, e.g. python3 -m pip install -e .") from None


SCENES_DIR = _bundled_scenes_dir()
DEFAULT_SCENE = "shelf_3x6"


@dataclass
class Scene:
    """A validated scene with its derived geometry.

    Movable shapes are numbered: `shapes[s]` is shape s (index 0 is the first object's), and
    `object_shapes[i]` the shape of the scene's object i. `cylinder` is the `[objects]`
    radius/height cylinder every object has unless the file says otherwise.
    """

    spec: SceneSpec
    path: Path | None
    urdf_path: Path
    base_pose: np.ndarray
    shelf_boxes: list[Placed]
    placements: list[Placement]  # usable placements only, indexed 0..P-1
    excluded: list[Placement]
    cylinder: Cylinder
    start: list[int] | None = None
    goal: list[int] | None = None
    object_names: list[str] = field(default_factory=list)
    obstacles: list[Placed] = field(default_factory=list)  # static obstacles besides the shelf
    shapes: list[Shape] = field(default_factory=list)
    shape_names: list[str] = field(default_factory=list)  # the [shapes] name of each shape ("default")
    object_shapes: list[int] = field(default_factory=list)
    _poses: dict[int, np.ndarray] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.shapes:
            self.shapes, self.shape_names = [self.cylinder], [DEFAULT_SHAPE]
        if len(self.object_shapes) != len(self.object_names):
            self.object_shapes = [0] * len(self.object_names)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def planner(self) -> PlannerSpec:
        return self.spec.planner

    @property
    def statics(self) -> list[Placed]:
        """Everything that never moves: the shelf's boxes, then the other obstacles."""
        return list(self.shelf_boxes) + list(self.obstacles)

    def placement(self, name: str) -> Placement:
        for p in self.placements:
            if p.name == name:
                return p
        raise SceneError(f"scene {self.name!r}: no usable placement {name!r}")

    def placement_names(self) -> list[str]:
        return [p.name for p in self.placements]

    def shape_index(self, shape: Shape) -> int:
        """The index of a movable shape of this scene (objects can only have these: grasps exist for them)."""
        for s, known in enumerate(self.shapes):
            if known == shape:
                return s
        raise SceneError(f"scene {self.name!r}: {shape.describe()} is not one of its object shapes "
                         f"({', '.join(k.describe() for k in self.shapes)})")

    def object_poses(self, shape: int = 0) -> np.ndarray:
        """Poses (P, 4, 4) of an object of shape `shape` standing on each placement."""
        if shape not in self._poses:
            sh = self.shapes[shape]
            self._poses[shape] = np.stack([sh.rest_pose(p.pose) for p in self.placements])
            self._poses[shape].setflags(write=False)
        return self._poses[shape]

    def object_pose(self, placement: int, shape: int = 0) -> np.ndarray:
        """Pose (4, 4) of an object of shape `shape` standing on a placement."""
        return self.object_poses(shape)[placement]

    def object_centres(self, shape: int = 0) -> np.ndarray:
        """Centres (P, 3) of an object (of shape `shape`, default the first) standing on each placement."""
        return self.object_poses(shape)[:, :3, 3].copy()

    def placed(self, placement: int, shape: int = 0, name: str = "") -> Placed:
        """An object of shape `shape` standing on a placement."""
        return Placed(self.shapes[shape], self.object_pose(placement, shape), name)

    @property
    def grasp_height(self) -> float:
        """Grasp point height above the support for the first shape (see `grasp_height_of`)."""
        return self.grasp_height_of(0)

    def grasp_height_of(self, shape: int) -> float:
        """Grasp point height above the support for objects of shape `shape` (default: half their height)."""
        gh = self.spec.objects.grasp_height
        return self.shapes[shape].height / 2.0 if gh is None else gh

    def shapes_for(self, names: list[str]) -> list[int]:
        """Shapes of objects by name: a scene object's own, else the scene objects' shapes in turn."""
        own = dict(zip(self.object_names, self.object_shapes))
        cycle = self.object_shapes or [0]
        return [own.get(n, cycle[i % len(cycle)]) for i, n in enumerate(names)]

    def support_names(self) -> list[str]:
        """Names of the statics objects stand on: the boards of the shelf levels and the box obstacles that
        carry placements (a held object may rest on these, so it keeps no safety margin from them)."""
        names = set()
        for p in self.placements + self.excluded:
            if p.support == "shelf":
                names.add("board" if p.level == 0 else f"board{p.level}")
            else:
                names.add(p.support)
        return sorted(names)

    def geometry_digest(self) -> str:
        """Hash of everything the grasps and roadmap depend on (not the objects' start/goal)."""
        d = self.spec.model_dump()
        d["objects"] = {k: d["objects"][k] for k in ("radius", "height", "grasp_height")}
        d["object_shapes"] = [s.to_dict() for s in self.shapes]
        statics = hashlib.sha256()
        for o in self.obstacles:
            statics.update(json.dumps([o.name, o.shape.to_dict(), o.pose.tolist()]).encode())
        d["statics"] = statics.hexdigest()
        d.pop("description", None)
        d.pop("name", None)
        d["planner"].pop("reachability", None)  # chooses between tables that are always built
        d["planner"].pop("max_perturbations", None)  # a limit of the solver's, not of what is built
        d["robot"].pop("max_acceleration", None)  # times trajectories; nothing built depends on it
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


# -- object shapes --------------------------------------------------------------------------------------


def _object_shapes(spec: SceneSpec, where: str, base_dir: Path | None,
                   movables: list[Movable]) -> tuple[list[Shape], list[str], list[int]]:
    """(distinct movable shapes, their names, shape index of each object).

    The shapes objects use come first, then the rest of [shapes]. The objects are the planning scene's
    movable ones when [moveit] names them (a shape is named after the first object that has it), else
    those of [objects].
    """
    o = spec.objects
    named: dict[str, Shape] = {DEFAULT_SHAPE: Cylinder(o.radius, o.height)}
    own: dict[str, Shape] = {}  # the movable objects' shapes, by the first object's name
    for m in movables:
        if not any(m.shape == sh for sh in own.values()):
            own[m.name] = m.shape
    named.update(own)
    for name, ss in spec.shapes.items():
        if name == DEFAULT_SHAPE:
            raise SceneError(f"{where}: field shapes.{name}: the name {DEFAULT_SHAPE!r} is reserved for the "
                             "objects.radius/height cylinder")
        if name in own:
            raise SceneError(f"{where}: field shapes.{name}: the name is taken by the shape of the planning "
                             f"scene's movable object {name!r}")
        try:
            named[name] = shape_from_dict(ss.model_dump(), where, f"shapes.{name}", base_dir, movable=True)
        except ShapeError as e:
            raise SceneError(str(e)) from None
    if movables:
        per_object = [next(n for n, sh in own.items() if sh == m.shape) for m in movables]
    else:
        per_object = [DEFAULT_SHAPE] * len(o.names) if o.shapes is None else list(o.shapes)
    if not movables and len(per_object) != len(o.names):
        raise SceneError(f"{where}: field objects.shapes: {len(per_object)} shapes for {len(o.names)} objects")
    for n in per_object:
        if n not in named:
            known = ", ".join(named)
            raise SceneError(f"{where}: field objects.shapes: {n!r} is not a shape of [shapes] (known: {known})")
    order = list(dict.fromkeys(per_object + [n for n in spec.shapes])) or [DEFAULT_SHAPE]
    shapes: list[Shape] = []
    names: list[str] = []
    index: dict[str, int] = {}
    for n in order:
        sh = named[n]
        if sh in shapes:
            index[n] = shapes.index(sh)
            continue
        index[n] = len(shapes)
        shapes.append(sh)
        names.append(n)
    return shapes, names, [index[n] for n in per_object]


def narrowest_width(shape: Shape) -> float:
    """The shape's smallest horizontal width (m) across a side grasp, over every approach direction."""
    _, R, _ = shape.local_box()
    turn = float(np.arctan2(R[1, 0], R[0, 0]))
    angles = np.concatenate([np.linspace(0.0, np.pi, 73), turn + np.arange(4) * np.pi / 2])
    return float(min(2.0 * shape.footprint_half(float(a))[1] for a in angles))


def _check_widths(spec: SceneSpec, shapes: list[Shape], shape_names: list[str], object_shapes: list[int],
                  names: list[str], where: str, movables: list[Movable]) -> None:
    """Every object shape must fit between the open fingers (robot.finger_opening) from some side."""
    opening = spec.robot.finger_opening
    for k, sh in enumerate(shapes):
        w = narrowest_width(sh)
        if w <= opening:
            continue
        users = [n for n, s in zip(names, object_shapes) if s == k]
        who = f"object {users[0]!r}" if users else f"shape {shape_names[k]!r}"
        fld = "moveit.objects" if movables and users else shape_field(shape_names[k], "radius")
        raise SceneError(f"{where}: field {fld}: {who} ({sh.describe()}) is {w * 1000:.1f} mm wide at its narrowest, "
                         f"wider than the gripper opens ({opening * 1000:.1f} mm, robot.finger_opening), so it "
                         "cannot be grasped")


# -- static obstacles ---------------------------------------------------------------------------------


def _obstacles(spec: SceneSpec, where: str, base_dir: Path | None) -> tuple[list[Placed], list[Movable]]:
    """The [[obstacles]] and the MoveIt planning scene's static collision objects, in the world frame; and the
    planning scene's collision objects that `moveit.objects` makes the movable objects, in its order."""
    out: list[Placed] = []
    for i, ob in enumerate(spec.obstacles):
        at = f"obstacles.{i}"
        try:
            shape = shape_from_dict(ob.shape_params(), where, at, base_dir)
        except ShapeError as e:
            raise SceneError(str(e)) from None
        frame = shelf_frame(need_shelf(spec, where, f"{at}.frame")) if ob.frame == "shelf" else np.eye(4)
        out.append(Placed(shape, frame @ transform(ob.xyz, ob.rpy), ob.name))
    movables: list[Movable] = []
    if spec.moveit is not None:
        m = spec.moveit
        path = Path(m.file) if base_dir is None or Path(m.file).is_absolute() else base_dir / m.file
        data = read_planning_scene(path, f"{where}: field moveit.file")
        objects = planning_scene_objects(data, str(path), transform(m.xyz, m.rpy), m.prefix)
        chosen = chosen_ids(objects, m.objects, where)
        movables = [as_movable(obj, m.prefix) for obj in objects if obj.id in chosen]
        out += [part for obj in objects if obj.id not in chosen for part in obj.parts]
    taken = {b.name for b in shelf_boxes(spec.shelf_used)}
    for placed in out:
        if placed.name in taken:
            raise SceneError(f"{where}: field obstacles: two static obstacles are named {placed.name!r} "
                             "(the shelf's boxes are board, top, board<k>, wall_left, wall_right, wall_back)")
        taken.add(placed.name)
    return out, movables


def _object_names(spec: SceneSpec, movables: list[Movable], where: str) -> list[str]:
    """The objects' names: the planning scene's movable objects when [moveit] names them, else objects.names."""
    if not movables:
        return list(spec.objects.names)
    for fld, default in (("names", ObjectsSpec().names), ("shapes", None)):
        if getattr(spec.objects, fld) != default:
            raise SceneError(f"{where}: field objects.{fld}: the objects are the planning scene's moveit.objects, "
                             f"so their {fld} come from it (leave objects.{fld} out; value "
                             f"{getattr(spec.objects, fld)!r})")
    return [m.name for m in movables]


def _resolve_problem(spec: SceneSpec, names: list[str], usable: list[Placement], where: str,
                     movables: list[Movable]) -> tuple[list[int] | None, list[int] | None]:
    """(start, goal) placement indices of the scene's own problem, if it has one; a planning scene's movable
    objects start where it has them unless objects.start says otherwise."""
    o = spec.objects
    if len(names) > len(usable):
        raise SceneError(f"{where}: field objects.names: {len(names)} objects but only {len(usable)} "
                         "usable placements")
    if len(set(names)) != len(names):
        raise SceneError(f"{where}: field objects.names: duplicate names in {names}")
    by_name = {p.name: p.index for p in usable}
    out: list[list[int] | None] = []
    for fld in ("start", "goal"):
        val = getattr(o, fld)
        if val is None and fld == "start" and movables:
            val = names
        if val is None:
            out.append(None)
            continue
        if len(val) != len(names):
            raise SceneError(f"{where}: field objects.{fld}: {len(val)} placements for {len(names)} objects")
        idx = []
        for name in val:
            if name not in by_name:
                raise SceneError(f"{where}: field objects.{fld}: {name!r} is not a usable placement")
            idx.append(by_name[name])
        if len(set(idx)) != len(idx):
            raise SceneError(f"{where}: field objects.{fld}: objects overlap, two share a placement in {val}")
        out.append(idx)
    if o.colors is not None and len(o.colors) != len(names):
        raise SceneError(f"{where}: field objects.colors: {len(o.colors)} colours for {len(names)} objects")
    return out[0], out[1]


def _format_validation(e: ValidationError, where: str) -> str:
    lines = []
    for err in e.errors(include_url=False):
        loc = ".".join(str(x) for x in err["loc"]) or "(top level)"
        if err["type"] == "extra_forbidden":
            lines.append(f"{where}: unknown field {loc!r}")
        else:
            value = repr(err.get("input"))
            value = value if len(value) <= 80 else value[:77] + "..."
            lines.append(f"{where}: field {loc}: {err['msg']} (value {value})")
    more = f" (and {len(lines) - 1} more problems)" if len(lines) > 1 else ""
    return lines[0] + more


def scene_from_dict(data: dict[str, Any], path: Path | None = None) -> Scene:
    """Validate a scene given as a dict (as parsed from TOML); relative files resolve next to `path`."""
    where = str(path) if path else "<scene>"
    base_dir = path.parent if path else None
    try:
        spec = SceneSpec.model_validate(data)
    except ValidationError as e:
        raise SceneError(_format_validation(e, where)) from None
    try:
        urdf = resolve_uri(spec.robot.urdf, base_dir)
    except RobotError as e:
        raise SceneError(f"{where}: field robot.urdf: {e} (value {spec.robot.urdf!r})") from None
    lo, hi = spec.robot.sample_lower, spec.robot.sample_upper
    if lo is not None and hi is not None:
        bad = [i for i, (a, b) in enumerate(zip(lo, hi)) if a > b]
        if bad:
            raise SceneError(f"{where}: field robot.sample_lower: above robot.sample_upper at joint {bad[0]} "
                             f"(value {lo[bad[0]]} > {hi[bad[0]]})")
    obstacles, movables = _obstacles(spec, where, base_dir)
    names = _object_names(spec, movables, where)
    shapes, shape_names, object_shapes = _object_shapes(spec, where, base_dir, movables)
    usable, excluded = scene_placements(spec, shapes, shape_names, obstacles, movables, where)
    _check_widths(spec, shapes, shape_names, object_shapes, names, where, movables)
    if not usable:
        if spec.grid_used is not None:
            raise SceneError(f"{where}: field grid.excluded: every placement is excluded")
        raise SceneError(f"{where}: field placements: the scene has no placements (no [shelf] to carry a grid, no "
                         "[[placements]], no moveit.objects)")
    start, goal = _resolve_problem(spec, names, usable, where, movables)
    return Scene(
        spec=spec,
        path=path,
        urdf_path=urdf,
        base_pose=transform(spec.robot.base_xyz, spec.robot.base_rpy),
        shelf_boxes=shelf_boxes(spec.shelf_used),
        placements=usable,
        excluded=excluded,
        cylinder=Cylinder(spec.objects.radius, spec.objects.height),
        start=start,
        goal=goal,
        object_names=names,
        obstacles=obstacles,
        shapes=shapes,
        shape_names=shape_names,
        object_shapes=object_shapes,
    )


def scene_path(name_or_path: str | Path | None) -> Path:
    """A scene file from a path, or a name in the bundled `scenes/` folder."""
    if name_or_path is None:
        name_or_path = DEFAULT_SCENE
    p = Path(name_or_path)
    if p.is_file():
        return p.resolve()
    for cand in (SCENES_DIR / p, SCENES_DIR / f"{p}.toml"):
        if cand.is_file():
            return cand
    known = ", ".join(bundled_scene_names())
    raise SceneError(f"scene {str(name_or_path)!r} not found (neither a file nor one of: {known})")


def load_scene(name_or_path: str | Path | None = None) -> Scene:
    """Read and validate a scene file (a path, or a bundled scene name)."""
    path = scene_path(name_or_path)
    raw = read_bounded(path, MAX_SCENE_BYTES, "scene file", SceneError)
    return scene_from_dict(parse_scene_toml(raw, str(path)), path)


def bundled_scene_names() -> list[str]:
    """Names of the bundled scenes (what `load_scene(name)` accepts besides a path)."""
    return sorted(q.stem for q in SCENES_DIR.glob("*.toml"))


def scene_from_bytes(raw: bytes, name: str) -> Scene:
    """A scene from file contents that have no place on disk (the workbench's upload), named `name` in errors.

    Such a scene cannot point at files next to it: its robot must be a `package://` URI, and it can have
    no mesh obstacles from files and no MoveIt planning scene.
    """
    where = name or "<upload>"
    data = parse_scene_toml(raw, where)
    robot = data.get("robot")
    urdf = robot.get("urdf") if isinstance(robot, dict) else None
    if urdf is not None and not (isinstance(urdf, str) and urdf.startswith("package://")):
        raise SceneError(f"{where}: field robot.urdf: an uploaded scene can only name a package:// URDF "
                         f"(value {str(urdf)[:80]!r})")
    files = ["moveit.file"] if data.get("moveit") is not None else []
    obstacles = data.get("obstacles")
    if isinstance(obstacles, list):
        files += [f"obstacles.{i}.file" for i, ob in enumerate(obstacles) if isinstance(ob, dict) and "file" in ob]
    if files:  # it would be read from the server's disk, relative to wherever the server runs
        raise SceneError(f"{where}: field {files[0]}: an uploaded scene cannot name other files (meshes and "
                         "MoveIt scenes load from scene files on disk)")
    try:
        return scene_from_dict(data, None)
    except SceneError as e:
        raise SceneError(str(e).replace("<scene>", where, 1).splitlines()[0]) from None


def scene_to_toml(spec: SceneSpec) -> str:
    """Serialise a scene spec back to TOML (for the workbench's save), through tomli-w.

    tomli-w quotes and escapes every string and writes nested tables and arrays of tables
    ([shapes.NAME], [[obstacles]], [[placements]]) correctly; empty lists and unset fields are left out.
    """
    d = spec.model_dump(exclude_none=True)
    for k in ("placements", "obstacles", "shapes"):
        if not d.get(k):
            d.pop(k, None)
    return tomli_w.dumps(d)
