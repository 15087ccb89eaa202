"""Shapes of movable objects and static obstacles (see base.py for the abstraction, one module per shape type).

To add a shape type: write a module here with a frozen dataclass subclassing
`Shape`, decorated with `register_shape`, import it below, and add its tests to
tests/lib/test_shapes.py (the generic fcl checks there run over every registered type).
Its fcl object comes from `fcl_geometry` through `Shape.collision_object`, and the
cache keys of built workspaces and swept volumes cover the new module without being
told (they hash every module of slrs.geometry).
"""

from slrs.geometry.shapes.base import (
    SHAPE_TYPES,
    SUPPORT_CLEARANCE,
    Placed,
    Shape,
    ShapeError,
    as_pose,
    overlap_depth,
    pose_yaw,
    register_shape,
    shape_from_dict,
    yaw_matrix,
)
from slrs.geometry.shapes.box import Box
from slrs.geometry.shapes.cylinder import Cylinder
from slrs.geometry.shapes.mesh import Mesh, load_mesh
from slrs.geometry.shapes.sphere import Sphere

__all__ = [
    "SHAPE_TYPES", "SUPPORT_CLEARANCE", "Box", "Cylinder", "Mesh", "Placed", "Shape", "ShapeError", "Sphere",
    "as_pose", "load_mesh", "overlap_depth", "pose_yaw", "register_shape", "shape_from_dict", "yaw_matrix",
]
