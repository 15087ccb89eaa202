"""Upright cylinders: the default movable object (radius, height), also usable as a static obstacle at any pose."""

from __future__ import annotations

import builtins
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar

import fcl
import numpy as np
import trimesh
from pydantic import Field

from slrs.geometry.shapes.base import Shape, ShapeParams, register_shape

FOOTPRINT_SIDES = 16  # sides of the polygon the footprint circumscribes the circle with


class CylinderParams(ShapeParams):
    radius: Annotated[float, Field(gt=0, le=5.0)]
    height: Annotated[float, Field(gt=0, le=10.0)]


@register_shape
@dataclass(frozen=True)
class Cylinder(Shape):
    """A cylinder with its axis along the shape frame's z, centred at the origin."""

    radius: float
    height: float

    type: ClassVar[str] = "cylinder"
    movable: ClassVar[bool] = True
    Params: ClassVar[builtins.type[ShapeParams]] = CylinderParams

    def fcl_geometry(self) -> Any:
        return fcl.Cylinder(self.radius, self.height)

    def local_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.zeros(3), np.eye(3), np.array([self.radius, self.radius, self.height / 2.0])

    def mesh(self) -> trimesh.Trimesh:
        return trimesh.creation.cylinder(radius=self.radius, height=self.height, sections=32)

    def params(self) -> dict[str, Any]:
        return {"radius": float(self.radius), "height": float(self.height)}

    def aabb_at(self, centre: np.ndarray) -> np.ndarray:
        """Axis-aligned bounds (2, 3) of the upright cylinder centred at `centre`."""
        half = np.array([self.radius, self.radius, self.height / 2.0])
        c = np.asarray(centre, dtype=float)
        return np.stack([c - half, c + half])

    def footprint(self, pose: np.ndarray) -> np.ndarray:
        """A regular polygon circumscribing the base circle (exact for an upright cylinder)."""
        if abs(pose[2, 2]) < 1.0 - 1e-9:
            return super().footprint(pose)
        a = np.linspace(0.0, 2 * np.pi, FOOTPRINT_SIDES, endpoint=False)
        r = self.radius / np.cos(np.pi / FOOTPRINT_SIDES)
        return pose[:2, 3] + r * np.stack([np.cos(a), np.sin(a)], axis=1)

    def footprint_half(self, yaw: float) -> np.ndarray:
        return np.array([self.radius, self.radius])

    @property
    def symmetry(self) -> float:
        return 0.0

    def shrunk(self, clearance: float) -> Cylinder:
        return Cylinder(self.radius, self.height - 2 * clearance)
