"""Scene files: the robot, the shelf, the placements, the objects and their shapes, static obstacles, planner settings.

A scene is a TOML file validated by pydantic (slrs.model.scene_spec); every
error names the file, the field and the offending value. `load_scene` returns a
plain `Scene` with the derived geometry (shelf boxes, obstacles, placements and
object shapes) computed once. Static obstacles, and the movable objects with their
start placements, may also come from a MoveIt planning-scene YAML file
(slrs.model.moveit). The shelf is generated from [shelf]; a file with no [shelf]
gets the default shelf only when it has no obstacles at all (see SceneSpec.shelf_used).
"""

from __future__ import annotations

import fnmatch
import hashlib
import importlib.resources
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fcl
import numpy as np
import tomli_w
from pydantic import ValidationError

from slrs.core.errors import SlrsError
from slrs.core.files import read_bounded
from slrs.geometry.shapes import (
    SUPPORT_CLEARANCE,
    Box,
    Cylinder,
    Placed,
    Shape,
    ShapeError,
    pose_yaw,
    shape_from_dict,
    yaw_matrix,
)
from slrs.geometry.transforms import transform
from slrs.model.moveit import CollisionObject, planning_scene_objects, read_planning_scene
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
NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")  # as scene_spec.Name: names placements and objects can have
MAX_TILT_DEG = 1.0  # how far from upright a planning scene's movable object may stand (float noise in quaternions)


@dataclass(frozen=True)
class Placement:
    """A spot on a support surface where an object may stand.

    `base` is the centre of the footprint on the surface; `yaw` turns the standing object about
    the vertical (grid placements follow the shelf); `surface_yaw` is the turn of the surface's own
    frame (the shelf's, or the box's it stands on), which grasp yaws are measured from. Grid
    placements have their row and column, named ones -1.
    """

    index: int
    name: str
    level: int
    row: int
    col: int
    base: np.ndarray
    yaw: float = 0.0
    support: str = "shelf"  # the shelf, or the box obstacle it stands on
    surface_yaw: float = 0.0  # world yaw (rad) of the support surface's x axis

    @property
    def pose(self) -> np.ndarray:
        """The support frame at this placement (4x4): origin at `base` on the surface, z up, turned by `yaw`."""
        T = np.eye(4)
        if self.yaw != 0.0:
            T[:3, :3] = yaw_matrix(self.yaw)
        T[:3, 3] = self.base
        return T

    def object_centre(self, height: float) -> np.ndarray:
        return self.base + np.array([0.0, 0.0, height / 2.0])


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


def placement_name(level: int, row: int, col: int) -> str:
    return f"r{row}c{col}" if level == 0 else f"l{level}r{row}c{col}"


def _shelf_frame(s: ShelfSpec) -> np.ndarray:
    """Front-centre of the lowest board's top face, x into the shelf, z up."""
    return transform(s.front_xyz, [0.0, 0.0, np.deg2rad(s.yaw_deg)])


def _need_shelf(spec: SceneSpec, where: str, fld: str) -> ShelfSpec:
    """The generated shelf, for a field that refers to it; a scene without one says how to get it."""
    if spec.shelf_used is None:
        raise SceneError(f"{where}: field {fld}: refers to the shelf, but the scene has none (a scene with "
                         "obstacles gets a generated shelf only from a [shelf] table)")
    return spec.shelf_used


def _shelf_boxes(s: ShelfSpec | None) -> list[Placed]:
    """Boards, side walls, back wall and top of the shelf, in the world frame (none without a shelf)."""
    if s is None:
        return []
    base = _shelf_frame(s)
    t, w, d = s.board_thickness, s.wall_thickness, s.depth
    level_h = s.clearance + t
    total_h = s.levels * level_h
    outer_w = s.width + 2 * w
    boxes: list[Placed] = []

    def add(name: str, size: list[float], centre: list[float]) -> None:
        boxes.append(Placed(Box((size[0], size[1], size[2])), base @ transform(centre), name))

    for lv in range(s.levels + 1):
        z = lv * level_h - t / 2.0
        name = "board" if lv == 0 else ("top" if lv == s.levels else f"board{lv}")
        add(name, [d + w, outer_w, t], [(d + w) / 2.0, 0.0, z])
    zc = total_h / 2.0 - t / 2.0
    hz = total_h + t
    add("wall_left", [d + w, w, hz], [(d + w) / 2.0, s.width / 2.0 + w / 2.0, zc])
    add("wall_right", [d + w, w, hz], [(d + w) / 2.0, -s.width / 2.0 - w / 2.0, zc])
    add("wall_back", [w, outer_w, hz], [d + w / 2.0, 0.0, zc])
    return boxes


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
        fld = "moveit.objects" if movables and users else _shape_field(shape_names[k], "radius")
        raise SceneError(f"{where}: field {fld}: {who} ({sh.describe()}) is {w * 1000:.1f} mm wide at its narrowest, "
                         f"wider than the gripper opens ({opening * 1000:.1f} mm, robot.finger_opening), so it "
                         "cannot be grasped")


def _shape_field(name: str, fld: str) -> str:
    return f"objects.{fld}" if name == DEFAULT_SHAPE else f"shapes.{name}"


# -- static obstacles ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class Movable:
    """A collision object of the planning scene that is one of the scene's movable objects."""

    name: str  # the object's name (prefix + id), also its start placement's
    shape: Shape  # upright, in its own frame (a box unturned: the pose carries the yaw)
    pose: np.ndarray  # the shape frame in the world, as the planning scene has it
    at: str  # where it was read, for errors


MAX_SINK = 0.01  # m: how far an object's bottom may lie above or below the box top it is set down on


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
        frame = _shelf_frame(_need_shelf(spec, where, f"{at}.frame")) if ob.frame == "shelf" else np.eye(4)
        out.append(Placed(shape, frame @ transform(ob.xyz, ob.rpy), ob.name))
    movables: list[Movable] = []
    if spec.moveit is not None:
        m = spec.moveit
        path = Path(m.file) if base_dir is None or Path(m.file).is_absolute() else base_dir / m.file
        data = read_planning_scene(path, f"{where}: field moveit.file")
        objects = planning_scene_objects(data, str(path), transform(m.xyz, m.rpy), m.prefix)
        chosen = _chosen(objects, m.objects, where)
        movables = [_movable(obj, m.prefix) for obj in objects if obj.id in chosen]
        out += [part for obj in objects if obj.id not in chosen for part in obj.parts]
    taken = {b.name for b in _shelf_boxes(spec.shelf_used)}
    for placed in out:
        if placed.name in taken:
            raise SceneError(f"{where}: field obstacles: two static obstacles are named {placed.name!r} "
                             "(the shelf's boxes are board, top, board<k>, wall_left, wall_right, wall_back)")
        taken.add(placed.name)
    return out, movables


def _chosen(objects: list[CollisionObject], patterns: list[str], where: str) -> set[str]:
    """The ids `moveit.objects` names (ids or fnmatch patterns); a pattern that matches nothing is an error."""
    ids = [o.id for o in objects]
    chosen: set[str] = set()
    for k, pat in enumerate(patterns):
        hit = {i for i in ids if fnmatch.fnmatchcase(i, pat)}
        if not hit:
            some = ", ".join(ids[:12]) + (", ..." if len(ids) > 12 else "")
            raise SceneError(f"{where}: field moveit.objects.{k}: {pat!r} matches no collision object of the "
                             f"planning scene (ids: {some})")
        chosen |= hit
    return chosen


def _movable(obj: CollisionObject, prefix: str) -> Movable:
    """A collision object as a movable object: one upright box or cylinder primitive."""
    if len(obj.parts) != 1:
        raise SceneError(f"{obj.at}: a movable object must be one box or cylinder primitive (it has "
                         f"{len(obj.parts)} parts)")
    part = obj.parts[0]
    if not isinstance(part.shape, (Box, Cylinder)):
        raise SceneError(f"{obj.at}: a {part.shape.type} cannot be a movable object (only a box or a cylinder)")
    tilt = float(np.degrees(np.arccos(np.clip(part.pose[2, 2], -1.0, 1.0))))
    if tilt > MAX_TILT_DEG:
        raise SceneError(f"{obj.at}: a movable object must stand upright (its z axis is {tilt:.1f} degrees from "
                         "vertical)")
    name = f"{prefix}{obj.id}"
    if not NAME_RE.fullmatch(name) or len(name) > 64:
        raise SceneError(f"{obj.at}: field id: {name!r} cannot name a movable object and its placement "
                         "(letters, digits, _, ., - only, at most 64)")
    T = np.eye(4)
    T[:3, :3] = yaw_matrix(pose_yaw(part.pose))
    T[:3, 3] = part.pose[:3, 3]
    return Movable(name, part.shape, T, obj.at)


# -- placements -----------------------------------------------------------------------------------------


def _grid_placements(spec: SceneSpec, g: GridSpec, shapes: list[Shape], shape_names: list[str],
                     where: str) -> tuple[list[Placement], list[Placement]]:
    s = _need_shelf(spec, where, "grid")
    base = _shelf_frame(s)
    yaw = float(np.deg2rad(s.yaw_deg))
    level_h = s.clearance + s.board_thickness
    levels = list(range(s.levels)) if g.levels is None else g.levels
    for lv in levels:
        if not 0 <= lv < s.levels:
            raise SceneError(f"{where}: field grid.levels: level {lv} does not exist (the shelf has {s.levels})")
    names_all = {placement_name(lv, r, c) for lv in levels for r in range(g.rows) for c in range(g.cols)}
    for name in g.excluded:
        if name not in names_all:
            raise SceneError(f"{where}: field grid.excluded: {name!r} is not a placement of the grid")
    halves = np.stack([sh.footprint_half(0.0) for sh in shapes])  # along the shelf's depth and width
    ex, ey = float(halves[:, 0].max()), float(halves[:, 1].max())
    usable: list[Placement] = []
    excluded: list[Placement] = []
    for lv in levels:
        for r in range(g.rows):
            for c in range(g.cols):
                x = g.front_margin + r * g.row_spacing
                y = (c - (g.cols - 1) / 2.0) * g.col_spacing
                if x + ex > s.depth or x - ex < 0:
                    raise SceneError(f"{where}: field grid: row {r} at depth {x:.3f} m lies outside the shelf "
                                     f"(depth {s.depth})")
                if abs(y) + ey > s.width / 2.0:
                    raise SceneError(f"{where}: field grid: column {c} at {y:+.3f} m lies outside the shelf "
                                     f"(width {s.width})")
                xyz = (base @ np.array([x, y, lv * level_h, 1.0]))[:3]
                name = placement_name(lv, r, c)
                lst = excluded if name in g.excluded else usable
                lst.append(Placement(len(lst), name, lv, r, c, xyz, yaw, "shelf", yaw))
    for k, sh in enumerate(shapes):
        hx, hy = halves[k]
        if g.row_spacing < 2 * hx or g.col_spacing < 2 * hy:
            spacing = min(g.row_spacing, g.col_spacing)
            if shape_names[k] == DEFAULT_SHAPE:
                raise SceneError(f"{where}: field objects.radius: {spec.objects.radius} makes objects on neighbouring "
                                 f"placements overlap (spacing {spacing})")
            raise SceneError(f"{where}: field shapes.{shape_names[k]}: a {sh.describe()} is "
                             f"{2 * hx:.3f} x {2 * hy:.3f} m on the board, so objects on neighbouring placements "
                             f"overlap (row spacing {g.row_spacing}, column spacing {g.col_spacing})")
    return usable, excluded


def _box_top(sup: Placed, at: str) -> tuple[np.ndarray, np.ndarray]:
    """(frame at the centre of a box's top face, z up; half extents (3,)), for objects standing on it."""
    assert isinstance(sup.shape, Box)
    G = sup.shape.geometry_pose(sup.pose)
    if G[2, 2] < 1.0 - 1e-6:
        raise SceneError(f"{at}: the top of box {sup.name!r} is not level, so nothing can stand on it")
    half = np.asarray(sup.shape.size) / 2.0
    return G @ transform([0.0, 0.0, half[2]]), half


def _check_fits(shapes: list[Shape], xy: np.ndarray, yaw: float, lo: np.ndarray, hi: np.ndarray, on: str,
                at: str) -> None:
    for sh in shapes:
        fh = sh.footprint_half(yaw)
        if np.any(xy - fh < lo - 1e-9) or np.any(xy + fh > hi + 1e-9):
            raise SceneError(f"{at}: a {sh.describe()} at {[round(float(v), 4) for v in xy]} does not fit on {on} "
                             f"(x in [{lo[0]:.3f}, {hi[0]:.3f}], y in [{lo[1]:.3f}, {hi[1]:.3f}] m)")


def _named_placements(spec: SceneSpec, shapes: list[Shape], obstacles: list[Placed], where: str,
                      first: int) -> list[Placement]:
    """The [[placements]] list, each checked to hold every object shape on its support surface."""
    by_name = {o.name: o for o in obstacles}
    out = []
    for i, ps in enumerate(spec.placements):
        at = f"{where}: field placements.{i} ({ps.name})"
        yaw = float(np.deg2rad(ps.yaw_deg))
        xy = np.array(ps.xy, dtype=float)
        if ps.on == "shelf":
            s = _need_shelf(spec, where, f"placements.{i}.on")
            if ps.level >= s.levels:
                raise SceneError(f"{at}.level: level {ps.level} does not exist (the shelf has {s.levels})")
            frame = _shelf_frame(s) @ transform([xy[0], xy[1], ps.level * (s.clearance + s.board_thickness)])
            lo, hi = np.array([0.0, -s.width / 2.0]), np.array([s.depth, s.width / 2.0])
            level = ps.level
            _check_fits(shapes, xy, yaw, lo, hi, "the shelf board", f"{at}.xy")
            for sh in shapes:
                if sh.height > s.clearance:
                    raise SceneError(f"{at}: a {sh.describe()} does not fit under the {s.clearance} m clearance")
        else:
            sup = by_name.get(ps.on)
            if sup is None or not isinstance(sup.shape, Box):
                boxes = ", ".join(o.name for o in obstacles if isinstance(o.shape, Box)) or "none"
                raise SceneError(f"{at}.on: {ps.on!r} is neither 'shelf' nor a box obstacle (box obstacles: {boxes})")
            top, half = _box_top(sup, f"{at}.on")
            frame = top @ transform([xy[0], xy[1], 0.0])
            level = -1
            _check_fits(shapes, xy, yaw, -half[:2], half[:2], repr(ps.on), f"{at}.xy")
        pose = frame @ transform(rpy=[0.0, 0.0, yaw])
        out.append(Placement(first + i, ps.name, level, -1, -1, pose[:3, 3].copy(), pose_yaw(pose), ps.on,
                             pose_yaw(frame)))
    return out


def _start_placements(movables: list[Movable], shapes: list[Shape], statics: list[Placed], where: str,
                      first: int) -> list[Placement]:
    """One placement per movable object where the planning scene has it, set down on the level box top under it.

    The support is the static box whose top face is within MAX_SINK of the object's bottom and holds its centre
    (the nearest such top); every object shape must fit on it there.
    """
    boxes = [b for b in statics if isinstance(b.shape, Box)]
    out = []
    for i, m in enumerate(movables):
        bottom = m.pose[:3, 3] - np.array([0.0, 0.0, m.shape.resting_offset])
        best: tuple[float, Placed, np.ndarray, np.ndarray, np.ndarray] | None = None
        for b in boxes:
            G = b.shape.geometry_pose(b.pose)
            if G[2, 2] < 1.0 - 1e-6:
                continue
            top, half = _box_top(b, m.at)
            local = np.linalg.inv(top) @ np.append(bottom, 1.0)
            if abs(local[2]) <= MAX_SINK and np.all(np.abs(local[:2]) <= half[:2]):
                if best is None or abs(local[2]) < best[0]:
                    best = (abs(local[2]), b, top, half, local[:2])
        if best is None:
            x, y, z = (round(float(v), 4) for v in bottom)
            raise SceneError(f"{m.at}: a movable object must stand on a static box, but no level box top lies "
                             f"within {MAX_SINK * 1000:.0f} mm of its bottom at ({x}, {y}, {z}) under its centre")
        _, sup, top, half, xy = best
        yaw = pose_yaw(m.pose) - pose_yaw(top)
        _check_fits(shapes, xy, yaw, -half[:2], half[:2], repr(sup.name), m.at)
        pose = top @ transform([xy[0], xy[1], 0.0], [0.0, 0.0, yaw])
        out.append(Placement(first + i, m.name, -1, -1, -1, pose[:3, 3].copy(), pose_yaw(pose), sup.name,
                             pose_yaw(top)))
    return out


def _collide(a: Shape, Ta: np.ndarray, b: Shape, Tb: np.ndarray) -> bool:
    oa, ob = a.collision_object(Ta), b.collision_object(Tb)
    return fcl.collide(oa, ob, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def _check_clear(places: list[Placement], shapes: list[Shape], shape_names: list[str], obstacles: list[Placed],
                 named: set[str], where: str) -> None:
    """Objects on placements must not meet a static obstacle, nor (for named placements) each other."""
    for p in places:
        for k, sh in enumerate(shapes):
            standing = sh.shrunk(SUPPORT_CLEARANCE)
            T = sh.rest_pose(p.pose)
            for ob in obstacles:
                if _overlap_aabb(standing.aabb(T), ob.aabb()) and _collide(standing, T, ob.shape, ob.pose):
                    fix = "exclude it in grid.excluded" if p.name not in named else "move it"
                    raise SceneError(f"{where}: field {'placements' if p.name in named else 'grid'}: an object "
                                     f"({shape_names[k]}: {sh.describe()}) on placement {p.name!r} would overlap "
                                     f"obstacle {ob.name!r} ({fix})")
    for i, a in enumerate(places):
        for b in places[i + 1:]:
            if a.name not in named and b.name not in named:
                continue  # grid neighbours are checked by their spacing
            for ka, sa in enumerate(shapes):
                for kb, sb in enumerate(shapes):
                    Ta, Tb = sa.rest_pose(a.pose), sb.rest_pose(b.pose)
                    if _overlap_aabb(sa.aabb(Ta), sb.aabb(Tb)) and _collide(sa, Ta, sb, Tb):
                        raise SceneError(f"{where}: field placements: objects on placements {a.name!r} and "
                                         f"{b.name!r} would overlap ({shape_names[ka]} and {shape_names[kb]})")


def _overlap_aabb(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a[0] <= b[1]) and np.all(b[0] <= a[1]))


def _placements(spec: SceneSpec, shapes: list[Shape], shape_names: list[str], obstacles: list[Placed],
                movables: list[Movable], where: str) -> tuple[list[Placement], list[Placement]]:
    s = spec.shelf_used
    for k, sh in enumerate(shapes):
        if s is not None and sh.height > s.clearance:
            fld = _shape_field(shape_names[k], "height")
            val = sh.height if shape_names[k] == DEFAULT_SHAPE else sh.describe()
            raise SceneError(f"{where}: field {fld}: {val} does not fit under the {s.clearance} m clearance")
    g = spec.grid_used
    usable, excluded = _grid_placements(spec, g, shapes, shape_names, where) if g is not None else ([], [])
    starts = _start_placements(movables, shapes, _shelf_boxes(s) + obstacles, where, len(usable))
    named = starts + _named_placements(spec, shapes, obstacles, where, len(usable) + len(starts))
    seen = {p.name for p in usable + excluded}
    for p in named:
        if p.name in seen:
            raise SceneError(f"{where}: field placements: two placements are named {p.name!r}")
        seen.add(p.name)
    usable = usable + named
    _check_clear(usable, shapes, shape_names, obstacles, {p.name for p in named}, where)
    return usable, excluded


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
    usable, excluded = _placements(spec, shapes, shape_names, obstacles, movables, where)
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
        shelf_boxes=_shelf_boxes(spec.shelf_used),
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
