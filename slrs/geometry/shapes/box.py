"""Boxes: a movable object standing upright (size, yaw about the vertical), or a static obstacle at any pose."""

from __future__ import annotations

import builtins
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, ClassVar

import fcl
import numpy as np
import trimesh
from pydantic import Field

from slrs.geometry.shapes.base import (
    Shape,
    ShapeParams,
    pose_yaw,
    register_shape,
    validate_params,
    wrap_angle,
    yaw_matrix,
)

Length = Annotated[float, Field(gt=0, le=10.0)]


class BoxParams(ShapeParams):
    size: Annotated[list[Length], Field(min_length=3, max_length=3)]
    yaw_deg: Annotated[float, Field(ge=-360.0, le=360.0)] = 0.0


@register_shape
@dataclass(frozen=True)
class Box(Shape):
    """A box of full side lengths `size`, centred at the shape frame's origin and turned by `yaw` about its z axis.

    Side grasps approach a vertical face head-on (a parallel gripper closes on the two faces
    beside it), so a box offers the face normals that fall inside the scene's approach yaws.
    """

    size: tuple[float, float, float]
    yaw: float = 0.0  # radians, about the shape frame's z axis

    type: ClassVar[str] = "box"
    movable: ClassVar[bool] = True
    Params: ClassVar[builtins.type[ShapeParams]] = BoxParams

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", tuple(float(s) for s in self.size))

    @classmethod
    def from_params(cls, params: dict[str, Any], where: str, field: str = "",
                    base_dir: Path | None = None) -> Box:
        p = validate_params(BoxParams, params, where, field)
        return cls((p.size[0], p.size[1], p.size[2]), float(np.deg2rad(p.yaw_deg)))

    def params(self) -> dict[str, Any]:
        out: dict[str, Any] = {"size": [float(s) for s in self.size]}
        if self.yaw != 0.0:
            out["yaw_deg"] = float(np.rad2deg(self.yaw))
        return out

    def fcl_geometry(self) -> Any:
        return fcl.Box(*self.size)

    def _turn(self) -> np.ndarray:
        return np.eye(3) if self.yaw == 0.0 else yaw_matrix(self.yaw)

    def geometry_pose(self, pose: np.ndarray) -> np.ndarray:
        if self.yaw == 0.0:
            return pose
        T = np.eye(4)
        T[:3, :3] = self._turn()
        return pose @ T

    def local_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.zeros(3), self._turn(), np.asarray(self.size, dtype=float) / 2.0

    def mesh(self) -> trimesh.Trimesh:
        T = np.eye(4)
        T[:3, :3] = self._turn()
        return trimesh.creation.box(extents=self.size, transform=T)

    @property
    def height(self) -> float:
        return self.size[2]

    @property
    def symmetry(self) -> float:
        return np.pi / 2 if abs(self.size[0] - self.size[1]) < 1e-12 else np.pi

    def side_grasps(self, support: np.ndarray, yaws: np.ndarray, grasp_height: float) -> list[tuple[np.ndarray, float]]:
        """Approaches along the face normals that lie within the range of the scene's yaws."""
        yaws = np.asarray(yaws, dtype=float)
        if len(yaws) == 0:
            return []
        lo, hi = float(yaws.min()) - 1e-9, float(yaws.max()) + 1e-9
        face = pose_yaw(support) + self.yaw
        normals = sorted({round(wrap_angle(face + k * np.pi / 2), 12) for k in range(4)})
        point = support[:3, 3] + np.array([0.0, 0.0, grasp_height])
        return [(point, float(a)) for a in normals if lo <= a <= hi]

    def shrunk(self, clearance: float) -> Box:
        return Box((self.size[0], self.size[1], self.size[2] - 2 * clearance), self.yaw)
