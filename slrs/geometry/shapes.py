"""Shapes of static obstacles and movable objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """An oriented box: a pose (4x4, box centre) and full side lengths."""

    name: str
    size: np.ndarray
    pose: np.ndarray

    @property
    def half(self) -> np.ndarray:
        return np.asarray(self.size, dtype=float) / 2.0

    def aabb(self) -> np.ndarray:
        """Axis-aligned bounds (2, 3): [min, max]."""
        ext = np.abs(self.pose[:3, :3]) @ self.half
        c = self.pose[:3, 3]
        return np.stack([c - ext, c + ext])


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder (axis along world z), centred at `centre`."""

    radius: float
    height: float

    def aabb_at(self, centre: np.ndarray) -> np.ndarray:
        half = np.array([self.radius, self.radius, self.height / 2.0])
        c = np.asarray(centre, dtype=float)
        return np.stack([c - half, c + half])


