"""The shape abstraction every movable object and static obstacle goes through, and the registry of shape types.

A `Shape` is geometry in its own frame (like pyroki's collision primitives): it
knows its fcl geometry, a bounding box (for the oriented-box prefilters and
SPITE's queries), a triangle mesh for drawing, how it stands on a support
surface, the footprint the overlap and drop rules use, and, for shapes that can
be carried, its side grasps. Where the shape is lives outside it, in a 4x4 pose
(`Placed` pairs the two). Shape types register themselves by name, so scene and
plan files find a new type without changes anywhere else.
"""

from __future__ import annotations

import builtins
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import fcl
import numpy as np
import trimesh
from pydantic import BaseModel, ConfigDict, ValidationError

from slrs.core.errors import SlrsError
from slrs.geometry.fcl_objects import collision_object

# m: how much shorter at each end an object is checked while it rests on or slides over a support
SUPPORT_CLEARANCE = 0.002

_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


class ShapeError(SlrsError):
    """Shape parameters that cannot describe a shape; the message names where they came from."""


class ShapeParams(BaseModel):
    """Base for the pydantic models that validate a shape type's parameters (unknown fields are errors).

    Strict and finite: `size = [true, 0.05, 0.1]` is not a 1 m box, "0.02" is not a number, NaN and inf are
    refused (as in scene files; plan files and MoveIt imports hand over plain lists and floats too)."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


P = TypeVar("P", bound=ShapeParams)

SHAPE_TYPES: dict[str, type[Shape]] = {}


def register_shape(cls: type[Shape]) -> type[Shape]:
    """Class decorator: make a shape type known to scene and plan files under `cls.type`."""
    SHAPE_TYPES[cls.type] = cls
    return cls


def yaw_matrix(yaw: float) -> np.ndarray:
    """3x3 rotation about the vertical axis."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pose_yaw(pose: np.ndarray) -> float:
    """The rotation about the vertical of a pose whose z axis is vertical."""
    return float(np.arctan2(pose[1, 0], pose[0, 0]))


def wrap_angle(a: float) -> float:
    """An angle in (-pi, pi]."""
    return float(-((-a + np.pi) % (2 * np.pi) - np.pi))


def as_pose(x: np.ndarray) -> np.ndarray:
    """A 4x4 pose from a pose or a centre (3,) (a pure translation)."""
    a = np.asarray(x, dtype=float)
    if a.shape == (4, 4):
        return a
    T = np.eye(4)
    T[:3, 3] = a.reshape(3)
    return T


class Shape(ABC):
    """Geometry in its own frame. Subclasses are frozen dataclasses registered with `register_shape`.

    Upright shapes (the movable ones) have their frame's z axis up and their
    centre at the frame origin; `height` is their vertical extent.
    """

    type: ClassVar[str]  # registry key, as written in scene and plan files
    movable: ClassVar[bool] = False  # may stand on a placement and be carried
    Params: ClassVar[builtins.type[ShapeParams]]  # validates the parameters of scene and plan files

    if TYPE_CHECKING:  # upright shapes have a height (a dataclass field or a property); nothing at runtime

        @property
        def height(self) -> float: ...

    # -- what every shape type defines ------------------------------------------------------------

    @abstractmethod
    def fcl_geometry(self) -> Any:
        """A new fcl collision geometry of the shape, in the geometry frame (see `geometry_pose`)."""

    @abstractmethod
    def local_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A box containing the shape, in the shape frame: centre (3,), rotation (3, 3), half extents (3,)."""

    @abstractmethod
    def mesh(self) -> trimesh.Trimesh:
        """A triangle mesh of the shape in the shape frame, for drawing."""

    @abstractmethod
    def params(self) -> dict[str, Any]:
        """The parameters `from_params` takes back (plain JSON/TOML values)."""

    @classmethod
    def from_params(cls, params: dict[str, Any], where: str, field: str = "", base_dir: Path | None = None) -> Shape:
        """Validate parameters as read from a file; errors name the file (`where`), the field and the value."""
        p = validate_params(cls.Params, params, where, field)
        return cls(**p.model_dump())

    # -- derived, overridable ---------------------------------------------------------------------

    def geometry_pose(self, pose: np.ndarray) -> np.ndarray:
        """Where the fcl geometry sits when the shape frame is at `pose` (the same pose unless overridden)."""
        return pose

    def collision_object(self, pose: np.ndarray | None = None) -> fcl.CollisionObject:
        """A new fcl collision object of the shape with its frame at `pose` (None: not placed yet; move it with
        `setTransform` to `geometry_pose` of the pose it takes)."""
        geometry = self.fcl_geometry()
        return collision_object(geometry) if pose is None else collision_object(geometry, self.geometry_pose(pose))

    def obb(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bounding oriented box at a pose: centre (3,), rotation (3, 3), half extents (3,)."""
        c, R, h = self.local_box()
        return pose[:3, :3] @ c + pose[:3, 3], pose[:3, :3] @ R, h

    def aabb(self, pose: np.ndarray) -> np.ndarray:
        """Axis-aligned bounds (2, 3) [min, max] at a pose (those of the bounding box, so they contain the shape)."""
        c, R, h = self.obb(pose)
        ext = np.abs(R) @ h
        return np.stack([c - ext, c + ext])

    def aabbs(self, poses: np.ndarray) -> np.ndarray:
        """Axis-aligned bounds (N, 2, 3) at many poses (N, 4, 4)."""
        c, R, h = self.local_box()
        C = np.einsum("nij,j->ni", poses[:, :3, :3], c) + poses[:, :3, 3]
        ext = np.einsum("nij,j->ni", np.abs(poses[:, :3, :3] @ R), h)
        return np.stack([C - ext, C + ext], axis=1)

    def corners(self, pose: np.ndarray) -> np.ndarray:
        """The 8 corners (8, 3) of the bounding box at a pose."""
        c, R, h = self.obb(pose)
        return c + (_CORNERS * h) @ R.T

    @property
    def resting_offset(self) -> float:
        """Height of the shape frame's origin above the shape's lowest point (upright shapes)."""
        c, R, h = self.local_box()
        return float((np.abs(R) @ h)[2] - c[2])

    def rest_pose(self, support: np.ndarray) -> np.ndarray:
        """The shape frame's pose when the shape stands on a support frame (z up, origin on the surface)."""
        return support @ _translation([0.0, 0.0, self.resting_offset])

    def footprint(self, pose: np.ndarray) -> np.ndarray:
        """Points (K, 2) in the world's xy plane whose convex hull contains the shape's vertical projection."""
        return self.corners(pose)[:, :2]

    def footprint_half(self, yaw: float) -> np.ndarray:
        """Half extents (2,) of the footprint along the x and y axes of a frame turned by `yaw` from the shape frame."""
        c, R, h = self.local_box()
        R2 = yaw_matrix(-yaw) @ R
        return (np.abs(R2) @ h)[:2] + np.abs((yaw_matrix(-yaw) @ c)[:2])

    def side_grasps(self, support: np.ndarray, yaws: np.ndarray, grasp_height: float) -> list[tuple[np.ndarray, float]]:
        """Front side grasps of the shape standing on `support`: (grasp point (3,), approach yaw) pairs.

        `yaws` are the scene's candidate approach yaws (world, radians); the grasp point is
        `grasp_height` above the support, on the shape's vertical axis. By default every yaw.
        """
        point = support[:3, 3] + np.array([0.0, 0.0, grasp_height])
        return [(point, float(y)) for y in yaws]

    def held_yaw(self, object_yaw: float, approach_yaw: float) -> float:
        """The shape frame's yaw relative to the approach, reduced by the shape's symmetry about its vertical axis.

        Grasps with the same value hold the shape in the same way, so one can pick and the other
        place. Shapes symmetric under every rotation (cylinders) return 0.
        """
        period = self.symmetry
        if period <= 0.0:
            return 0.0
        r = (object_yaw - approach_yaw) % period
        if r > period - 1e-6 or r < 1e-6:
            return 0.0
        return round(float(r), 9)

    @property
    def symmetry(self) -> float:
        """Smallest rotation about the vertical axis that maps the shape onto itself (0: any rotation)."""
        return 2 * np.pi

    def shrunk(self, clearance: float) -> Shape:
        """The shape `2 * clearance` shorter (its top and bottom each moved in by `clearance`)."""
        raise ShapeError(f"a {self.type} cannot be carried, so it has no shortened form")

    def to_dict(self) -> dict[str, Any]:
        """{"type": ..., parameters}: what scene and plan files write."""
        return {"type": self.type, **self.params()}

    def describe(self) -> str:
        """A short human-readable description (for error messages and panels)."""
        return f"{self.type} " + ", ".join(f"{k}={_fmt(v)}" for k, v in self.params().items())


@dataclass(frozen=True, eq=False)
class Placed:
    """A shape at a pose (4x4, the shape frame in the world), optionally named.

    An obstacle, or an object where it stands.
    """

    shape: Shape
    pose: np.ndarray
    name: str = ""

    def aabb(self) -> np.ndarray:
        return self.shape.aabb(self.pose)

    def obb(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.shape.obb(self.pose)

    def collision_object(self) -> fcl.CollisionObject:
        """A new fcl collision object of the shape where it stands."""
        return self.shape.collision_object(self.pose)

    @property
    def half(self) -> np.ndarray:
        """Half extents of the shape's bounding box (a box's half size)."""
        return self.shape.local_box()[2]

    @property
    def size(self) -> np.ndarray:
        """Full side lengths of the shape's bounding box (a box's size)."""
        return 2.0 * self.half


def overlap_depth(a: Placed, b: Placed) -> float:
    """How deep two placed shapes overlap (m, fcl's penetration depth); 0.0 when they are apart or only touch.

    The workbench's and the scene files' rule for objects and obstacles: standing side by side or
    resting on a board is fine, overlapping is not.
    """
    A, B = a.aabb(), b.aabb()
    if not (np.all(A[0] <= B[1]) and np.all(B[0] <= A[1])):
        return 0.0
    objs = [a.collision_object(), b.collision_object()]
    res = fcl.CollisionResult()
    if fcl.collide(objs[0], objs[1], fcl.CollisionRequest(num_max_contacts=8, enable_contact=True), res) == 0:
        return 0.0
    return max((float(c.penetration_depth) for c in res.contacts), default=0.0)


def shape_from_dict(data: Any, where: str, field: str = "", base_dir: Path | None = None,
                    movable: bool = False) -> Shape:
    """Any registered shape from {"type": ..., parameters}.

    Errors name `where` (the file), `field` (where in it the shape is written) and the value;
    `base_dir` resolves relative mesh paths; movable=True refuses static-only types.
    """
    if not isinstance(data, dict):
        raise ShapeError(f"{where}: field {field or '(shape)'}: a shape must be a table with a 'type' (value {data!r})")
    params = dict(data)
    kind = params.pop("type", None)
    if kind not in SHAPE_TYPES:
        known = ", ".join(sorted(SHAPE_TYPES))
        what = "missing shape type" if kind is None else f"unknown shape type {kind!r}"
        raise ShapeError(f"{where}: field {_join(field, 'type')}: {what} (known: {known})")
    cls = SHAPE_TYPES[kind]
    if movable and not cls.movable:
        movables = ", ".join(sorted(k for k, c in SHAPE_TYPES.items() if c.movable))
        raise ShapeError(f"{where}: field {_join(field, 'type')}: a {kind} can only be a static obstacle "
                         f"(objects are: {movables})")
    return cls.from_params(params, where, field, base_dir)


def validate_params(model: type[P], params: dict[str, Any], where: str, field: str = "") -> P:
    """Validate with pydantic; the first problem becomes a one-line ShapeError naming file, field and value."""
    try:
        return model.model_validate(params)
    except ValidationError as e:
        err = e.errors()[0]
        loc = _join(field, ".".join(str(x) for x in err["loc"]))
        if err["type"] == "extra_forbidden":
            raise ShapeError(f"{where}: unknown field {loc!r}") from None
        value = repr(err.get("input"))
        value = value if len(value) <= 80 else value[:77] + "..."  # an inline mesh's vertices, not 30,000 lines
        raise ShapeError(f"{where}: field {loc}: {err['msg']} (value {value})") from None


def _join(prefix: str, name: str) -> str:
    return f"{prefix}.{name}" if prefix and name else (prefix or name or "(top level)")


def _translation(xyz: list[float]) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = xyz
    return T


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, (list, tuple)) and len(v) <= 4:
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, (list, tuple)):
        return f"<{len(v)} values>"
    return str(v)
