"""Reference computations built without slrs' own kinematics or collision code.

Tests compare slrs against these: yourdfpy for kinematics, and fcl objects made
here from the URDF's collision meshes (loaded by yourdfpy/trimesh) for collisions.
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import fcl
import numpy as np
import yourdfpy

from slrs.model.robot import resolve_uri


def load_urdf(path: Path, collision: bool = False) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(
        str(path),
        load_meshes=False,
        build_scene_graph=True,
        build_collision_scene_graph=collision,
        load_collision_meshes=collision,
        filename_handler=lambda fname: str(resolve_uri(fname, Path(path).parent)),
    )


class ReferenceArm:
    """The arm's collision meshes as fcl objects, posed by yourdfpy's scene graph."""

    def __init__(self, urdf_path: Path, base_pose: np.ndarray, joint_names: list[str]) -> None:
        self.urdf = load_urdf(urdf_path, collision=True)
        self.base_pose = base_pose
        self.joint_names = joint_names

    @cached_property
    def _models(self) -> dict[str, fcl.CollisionObject]:
        out = {}
        for name, mesh in self.urdf.collision_scene.geometry.items():
            m = fcl.BVHModel()
            m.beginModel(len(mesh.vertices), len(mesh.faces))
            m.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int32))
            m.endModel()
            out[name] = fcl.CollisionObject(m)
        return out

    def posed(self, q: np.ndarray) -> list[tuple[str, fcl.CollisionObject]]:
        """(link name, fcl object) for every collision geometry at configuration q."""
        self.urdf.update_cfg(dict(zip(self.joint_names, q)))
        scene = self.urdf.collision_scene
        out = []
        for node in scene.graph.nodes_geometry:
            T, geom = scene.graph[node]
            T = self.base_pose @ T
            obj = self._models[geom]
            obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
            link = scene.graph.transforms.parents.get(node, node)
            out.append((link, obj))
        return out

    def hits(self, q: np.ndarray, obstacles: list[fcl.CollisionObject]) -> bool:
        """Does any link touch any obstacle at q?"""
        for _, obj in self.posed(q):
            for o in obstacles:
                if fcl.collide(obj, o, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                    return True
        return False


def fcl_box(size: np.ndarray, pose: np.ndarray) -> fcl.CollisionObject:
    o = fcl.CollisionObject(fcl.Box(*size))
    o.setTransform(fcl.Transform(pose[:3, :3], pose[:3, 3]))
    return o


def fcl_cylinder(radius: float, height: float, centre: np.ndarray, R: np.ndarray | None = None) -> fcl.CollisionObject:
    o = fcl.CollisionObject(fcl.Cylinder(radius, height))
    o.setTransform(fcl.Transform(np.eye(3) if R is None else R, np.asarray(centre, float)))
    return o
