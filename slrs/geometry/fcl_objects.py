"""fcl objects of the library's geometry, made in one place: poses as fcl transforms, triangle meshes as
BVH models, and collision objects of geometry at a pose.

Shapes (`Shape.collision_object`), robot bodies (`Body.collision_object`), the collision checker,
continuous-time checking and SPITE all build their fcl objects through these.
"""

from __future__ import annotations

from typing import Any

import fcl
import numpy as np


def fcl_transform(T: np.ndarray) -> fcl.Transform:
    """A 4x4 pose as an fcl transform (rotation and translation)."""
    return fcl.Transform(T[:3, :3], T[:3, 3])


def mesh_model(vertices: np.ndarray, faces: np.ndarray) -> fcl.BVHModel:
    """A triangle mesh (V, 3) vertices, (F, 3) faces as an fcl BVH model."""
    m = fcl.BVHModel()
    m.beginModel(len(vertices), len(faces))
    m.addSubModel(np.asarray(vertices, dtype=float), np.asarray(faces, dtype=np.int32))
    m.endModel()
    return m


def collision_object(geometry: Any, pose: np.ndarray | None = None) -> fcl.CollisionObject:
    """An fcl collision object of `geometry` at `pose` (4x4; the identity when None: to be moved later)."""
    if pose is None:
        return fcl.CollisionObject(geometry)
    return fcl.CollisionObject(geometry, fcl_transform(pose))
