"""Obstacles and movable objects from a MoveIt planning scene written as YAML (a moveit_msgs/PlanningScene).

What is read: `world.collision_objects`, each with an `id`, an optional object
`pose`, `primitives` (shape_msgs/SolidPrimitive: type BOX=1, SPHERE=2,
CYLINDER=3, or their names) with one `primitive_poses` entry each, and `meshes`
(shape_msgs/Mesh: `vertices` as x/y/z, `triangles` as `vertex_indices`) with
one `mesh_poses` entry each. Part poses are relative to the object pose (as
in MoveIt since Noetic); a missing object pose, like an all-zero quaternion, is the identity. Every pose is
in the planning scene's frame, which the scene file places in the world. A pose's position and
orientation are mappings (`x`, `y`, `z`, `w`) or lists in that order (`[x, y, z]`, `[x, y, z, w]`),
the two ways tools write them.

Each primitive or mesh becomes one part named after its object (`id`, or
`id/k` for the k-th part of an object with several); the scene file decides which
objects are static obstacles and which are its movable objects (slrs.model.scene). Cones, planes and any
other type are errors naming the object, as are missing or mismatched poses.
Everything else in the message (robot state, octomap, colours) is ignored.
"""

from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from slrs.geometry.shapes import Box, Cylinder, Placed, Shape, ShapeError, Sphere, pose_yaw, yaw_matrix
from slrs.geometry.shapes.mesh import MAX_FACES, Mesh, mesh_from_arrays
from slrs.model.scene_spec import NAME_MAX, NAME_PATTERN, SceneError

BOX, SPHERE, CYLINDER, CONE = 1, 2, 3, 4
PRIMITIVE_NAMES = {"box": BOX, "sphere": SPHERE, "cylinder": CYLINDER, "cone": CONE}
MAX_FILE_BYTES = 50_000_000
MAX_PARTS = 5_000  # primitives and meshes in all: YAML aliases can repeat a list without making the file bigger
NAME_RE = re.compile(NAME_PATTERN)  # scene_spec.Name's: names placements and objects can have
MAX_TILT_DEG = 1.0  # how far from upright a planning scene's movable object may stand (float noise in quaternions)
ADD, APPEND = 0, 2  # CollisionObject.operation values that describe objects present in the scene


@dataclass(frozen=True)
class CollisionObject:
    """One collision object of a planning scene: its id, where it was read (for errors) and its parts in the world."""

    id: str
    at: str  # "<file>: object '<id>' (world.collision_objects.<i>)"
    parts: list[Placed]


def read_planning_scene(path: Path, where: str) -> Any:
    """The parsed YAML of a planning-scene file; `where` names the scene file field that points to it, for errors."""
    if not path.is_file():
        raise SceneError(f"{where}: file not found (value {str(path)!r})")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise SceneError(f"{where}: {str(path)!r} is larger than {MAX_FILE_BYTES // 1_000_000} MB")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        raise SceneError(f"{path}: not valid YAML{at} ({getattr(e, 'problem', None) or e})") from None
    except RecursionError:
        raise SceneError(f"{path}: not valid YAML (nested too deeply)") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SceneError(f"{where}: cannot read {str(path)!r} ({e})") from None


def load_planning_scene(path: Path, where: str, world_T: np.ndarray | None = None, prefix: str = "") -> list[Placed]:
    """Read a planning-scene YAML file as static obstacles; `where` names the scene file field that points to it."""
    data = read_planning_scene(path, where)
    return planning_scene_obstacles(data, str(path), np.eye(4) if world_T is None else world_T, prefix)


def planning_scene_obstacles(data: Any, where: str, world_T: np.ndarray, prefix: str = "") -> list[Placed]:
    """The obstacles of a parsed planning scene, placed in the world by `world_T` (the scene frame's pose)."""
    return [part for obj in planning_scene_objects(data, where, world_T, prefix) for part in obj.parts]


def planning_scene_objects(data: Any, where: str, world_T: np.ndarray, prefix: str = "") -> list[CollisionObject]:
    """The collision objects of a parsed planning scene, each with its parts placed in the world by `world_T`.

    A part is named after its object (`prefix` + id, or `prefix` + id/k for the k-th part of several).
    """
    world = data.get("world") if isinstance(data, dict) else None
    objects = world.get("collision_objects") if isinstance(world, dict) else None
    if not isinstance(objects, list):
        raise SceneError(f"{where}: field world.collision_objects: missing or not a list "
                         "(expected a moveit_msgs/PlanningScene in YAML)")
    out: list[CollisionObject] = []
    n_parts = 0
    frame = None
    total_faces = 0
    if len(objects) > MAX_PARTS:
        raise SceneError(f"{where}: field world.collision_objects: {len(objects)} objects, more than {MAX_PARTS}")
    for i, obj in enumerate(objects):
        at = f"world.collision_objects.{i}"
        if not isinstance(obj, dict) or not isinstance(obj.get("id"), str) or not obj["id"]:
            raise SceneError(f"{where}: field {at}.id: every collision object needs a non-empty id")
        oid = obj["id"]
        tag = f"{where}: object {oid!r} ({at})"
        fid = (obj.get("header") or {}).get("frame_id") if isinstance(obj.get("header"), dict) else None
        if fid:
            fid = str(fid).lstrip("/")
            if frame is None:
                frame = fid
            elif fid != frame:
                raise SceneError(f"{tag}: field header.frame_id: {fid!r} differs from {frame!r}; all objects "
                                 "must be given in one frame")
        op = obj.get("operation", ADD)
        if op not in (ADD, APPEND):
            raise SceneError(f"{tag}: field operation: {op!r} does not add the object (use ADD = 0)")
        for key in ("planes", "plane_poses"):
            if obj.get(key):
                raise SceneError(f"{tag}: field {key}: planes are not supported (use a thin box)")
        T_obj = world_T @ _pose(obj.get("pose"), f"{tag}: field pose")
        parts = []
        prims = obj.get("primitives") or []
        poses = obj.get("primitive_poses") or []
        if not isinstance(prims, list) or not isinstance(poses, list) or len(prims) != len(poses):
            raise SceneError(f"{tag}: fields primitives and primitive_poses: {_len(prims)} primitives but "
                             f"{_len(poses)} poses")
        if n_parts + len(prims) > MAX_PARTS:
            raise SceneError(f"{tag}: field primitives: more than {MAX_PARTS} primitives and meshes in all")
        for k, (prim, pose) in enumerate(zip(prims, poses)):
            shape = _primitive(prim, f"{tag}: field primitives.{k}")
            parts.append((shape, T_obj @ _pose(pose, f"{tag}: field primitive_poses.{k}")))
        meshes = obj.get("meshes") or []
        mposes = obj.get("mesh_poses") or []
        if not isinstance(meshes, list) or not isinstance(mposes, list) or len(meshes) != len(mposes):
            raise SceneError(f"{tag}: fields meshes and mesh_poses: {_len(meshes)} meshes but {_len(mposes)} poses")
        if n_parts + len(parts) + len(meshes) > MAX_PARTS:
            raise SceneError(f"{tag}: field meshes: more than {MAX_PARTS} primitives and meshes in all")
        for k, (mesh, pose) in enumerate(zip(meshes, mposes)):
            from_mesh = _mesh(mesh, f"{tag}: field meshes.{k}")
            total_faces += len(from_mesh.faces)
            if total_faces > MAX_FACES:
                raise SceneError(f"{tag}: field meshes.{k}: the planning scene's meshes have more than "
                                 f"{MAX_FACES} triangles in all")
            parts.append((from_mesh, T_obj @ _pose(pose, f"{tag}: field mesh_poses.{k}")))
        if not parts:
            raise SceneError(f"{tag}: has no primitives and no meshes")
        n_parts += len(parts)
        placed = [Placed(shape, T, f"{prefix}{oid}" if len(parts) == 1 else f"{prefix}{oid}/{k}")
                  for k, (shape, T) in enumerate(parts)]
        out.append(CollisionObject(oid, tag, placed))
    return out


def _len(x: Any) -> int | str:
    return len(x) if isinstance(x, list) else "no list of"


def _primitive(prim: Any, at: str) -> Shape:
    """A SolidPrimitive as a shape: BOX [x, y, z], SPHERE [radius], CYLINDER [height, radius] (axis along z)."""
    if not isinstance(prim, dict):
        raise SceneError(f"{at}: not a primitive (value {prim!r})")
    kind = prim.get("type")
    code = PRIMITIVE_NAMES.get(kind.lower()) if isinstance(kind, str) else kind
    if code not in (BOX, SPHERE, CYLINDER):
        name = "cone" if code == CONE else repr(kind)
        raise SceneError(f"{at}.type: primitive type {name} is not supported (box = 1, sphere = 2, cylinder = 3)")
    dims = prim.get("dimensions")
    want = {BOX: 3, SPHERE: 1, CYLINDER: 2}[code]
    if (not isinstance(dims, list) or len(dims) < want
            or not all(isinstance(d, (int, float)) and not isinstance(d, bool) for d in dims[:want])):
        raise SceneError(f"{at}.dimensions: a {_type_name(code)} needs {want} numbers (value {dims!r})")
    d = [float(x) for x in dims[:want]]
    if not all(np.isfinite(x) and x > 0 for x in d):
        raise SceneError(f"{at}.dimensions: sizes must be positive (value {dims!r})")
    try:
        if code == BOX:
            return Box.from_params({"size": d}, at)
        if code == SPHERE:
            return Sphere.from_params({"radius": d[0]}, at)
        return Cylinder.from_params({"radius": d[1], "height": d[0]}, at)
    except ShapeError as e:
        raise SceneError(str(e)) from None


def _type_name(code: int) -> str:
    return {BOX: "box", SPHERE: "sphere", CYLINDER: "cylinder"}[code]


def _mesh(mesh: Any, at: str) -> Mesh:
    if not isinstance(mesh, dict):
        raise SceneError(f"{at}: not a mesh (value {mesh!r})")
    verts, tris = mesh.get("vertices") or [], mesh.get("triangles") or []
    if not isinstance(verts, list) or not isinstance(tris, list):
        raise SceneError(f"{at}: vertices and triangles must be lists")
    if len(tris) > MAX_FACES or len(verts) > 3 * MAX_FACES:
        raise SceneError(f"{at}: {len(tris)} triangles and {len(verts)} vertices, more than the {MAX_FACES} "
                         "triangles allowed (simplify it)")
    try:
        V = np.array([[float(v[c]) for c in "xyz"] for v in verts], dtype=float)
        F = np.array([[int(i) for i in t["vertex_indices"]] for t in tris], dtype=np.int64)
    except (KeyError, TypeError, ValueError):
        raise SceneError(f"{at}: vertices need x, y, z and triangles need vertex_indices") from None
    try:
        return mesh_from_arrays(V.reshape(-1, 3), F.reshape(-1, 3) if F.size % 3 == 0 else F, at)
    except ShapeError as e:
        raise SceneError(str(e)) from None


def _pose(p: Any, at: str) -> np.ndarray:
    """A geometry_msgs/Pose as a 4x4; missing means identity.

    `position` is a mapping with x, y, z or a list [x, y, z]; `orientation` a mapping with x, y, z, w
    or a list [x, y, z, w] (the order of the message's fields, as `yaml` dumps of ROS messages write it).
    Missing mapping keys are 0 (w too: an all-zero quaternion is the identity, as MoveIt reads it).
    """
    T = np.eye(4)
    if p is None:
        return T
    if not isinstance(p, dict):
        raise SceneError(f"{at}: not a pose, expected position and orientation (value {_short(p)})")
    unknown = sorted(str(k) for k in p if k not in ("position", "orientation"))
    if unknown:
        raise SceneError(f"{at}.{unknown[0]}: a pose has only position and orientation (value {_short(p)})")
    pos = _components(p.get("position"), "xyz", f"{at}.position")
    rot = p.get("orientation")
    q = np.array([1.0, 0.0, 0.0, 0.0]) if rot is None else _components(rot, "xyzw", f"{at}.orientation")[[3, 0, 1, 2]]
    T[:3, 3] = pos
    n = np.linalg.norm(q)
    if n < 1e-9:
        return T  # an all-zero quaternion is the neutral orientation, as MoveIt reads it
    w, x, y, z = q / n
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return T


def _components(v: Any, keys: str, at: str) -> np.ndarray:
    """A position (keys "xyz") or quaternion ("xyzw") from a mapping of those keys or a list in that order."""
    n = len(keys)
    form = f"a mapping of {', '.join(keys)} or a list [{', '.join(keys)}]"
    if v is None:
        return np.zeros(n)
    if isinstance(v, dict):
        extra = sorted(str(k) for k in v if k not in keys)
        if extra:
            raise SceneError(f"{at}.{extra[0]}: not one of {', '.join(keys)} (expected {form}; value {_short(v)})")
        vals = [v.get(c, 0.0) for c in keys]
    elif isinstance(v, list):
        if len(v) != n:
            raise SceneError(f"{at}: a list of {len(v)} numbers, expected {n} (expected {form}; value {_short(v)})")
        vals = list(v)
    else:
        raise SceneError(f"{at}: expected {form} (value {_short(v)})")
    for c, x in zip(keys, vals):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not np.isfinite(x):
            raise SceneError(f"{at}.{c}: not a finite number (value {_short(x)})")
    return np.array(vals, dtype=float)


def _short(v: Any) -> str:
    r = repr(v)
    return r if len(r) <= 80 else r[:77] + "..."


@dataclass(frozen=True)
class Movable:
    """A collision object of the planning scene that is one of the scene's movable objects."""

    name: str  # the object's name (prefix + id), also its start placement's
    shape: Shape  # upright, in its own frame (a box unturned: the pose carries the yaw)
    pose: np.ndarray  # the shape frame in the world, as the planning scene has it
    at: str  # where it was read, for errors


def chosen_ids(objects: list[CollisionObject], patterns: list[str], where: str) -> set[str]:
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


def as_movable(obj: CollisionObject, prefix: str) -> Movable:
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
    if not NAME_RE.fullmatch(name) or len(name) > NAME_MAX:
        raise SceneError(f"{obj.at}: field id: {name!r} cannot name a movable object and its placement "
                         f"(letters, digits, _, ., - only, at most {NAME_MAX})")
    T = np.eye(4)
    T[:3, :3] = yaw_matrix(pose_yaw(part.pose))
    T[:3, 3] = part.pose[:3, 3]
    return Movable(name, part.shape, T, obj.at)
