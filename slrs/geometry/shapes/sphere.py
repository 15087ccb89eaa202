"""Spheres: static obstacles only (a ball cannot stand still on a placement)."""

from __future__ import annotations

import builtins
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar

import fcl
import numpy as np
import trimesh
from pydantic import Field

from slrs.geometry.shapes.base import Shape, ShapeParams, register_shape


class SphereParams(ShapeParams):
    radius: Annotated[float, Field(gt=0, le=5.0)]


@register_shape
@dataclass(frozen=True)
class Sphere(Shape):
    """A sphere centred at the shape frame's origin."""

    radius: float

    type: ClassVar[str] = "sphere"
    Params: ClassVar[builtins.type[ShapeParams]] = SphereParams

    def fcl_geometry(self) -> Any:
        return fcl.Sphere(self.radius)

    def local_box(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.zeros(3), np.eye(3), np.full(3, float(self.radius))

    def mesh(self) -> trimesh.Trimesh:
        return trimesh.creation.icosphere(subdivisions=3, radius=self.radius)

    def params(self) -> dict[str, Any]:
        return {"radius": float(self.radius)}

    @property
    def height(self) -> float:
        return 2.0 * self.radius

    @property
    def symmetry(self) -> float:
        return 0.0
