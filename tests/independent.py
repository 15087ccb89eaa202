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


def fcl_shape(shape: dict, pose: np.ndarray) -> fcl.CollisionObject:
    """An fcl object for a plan file's shape entry ({"type": ..., parameters}), made here from the entry alone.

    Conventions (the plan file's): boxes are centred, `size` full side lengths, turned by
    `yaw_deg` about their z axis; cylinders have their axis along z and are centred; spheres
    are centred; meshes are inline vertices and triangles in the pose's frame.
    """
    kind = shape["type"]
    R, t = np.asarray(pose, float)[:3, :3], np.asarray(pose, float)[:3, 3]
    if kind == "box":
        yaw = np.deg2rad(shape.get("yaw_deg", 0.0))
        c, s = np.cos(yaw), np.sin(yaw)
        R = R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        geom = fcl.Box(*shape["size"])
    elif kind == "cylinder":
        geom = fcl.Cylinder(shape["radius"], shape["height"])
    elif kind == "sphere":
        geom = fcl.Sphere(shape["radius"])
    elif kind == "mesh":
        geom = fcl.BVHModel()
        V, F = np.asarray(shape["vertices"], float), np.asarray(shape["faces"], np.int32)
        geom.beginModel(len(V), len(F))
        geom.addSubModel(V, F)
        geom.endModel()
    else:
        raise ValueError(f"unknown shape type {kind!r}")
    o = fcl.CollisionObject(geom)
    o.setTransform(fcl.Transform(R, t))
    return o


def _hit(a: fcl.CollisionObject, b: fcl.CollisionObject) -> bool:
    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def plan_replay(data: dict, first: bool = False) -> list[tuple]:
    """Replay a plan file (version 1 or 2) with fcl objects made here and yourdfpy kinematics.

    Returns the collisions found as (action, motion kind, waypoint, "arm" or "held"); with
    first=True, stops at the first one.
    """
    r = data["robot"]
    base = np.array(r["base_pose"])
    arm = ReferenceArm(r["urdf"], base, r["joint_names"])
    statics = [fcl_box(np.array(b["size"]), np.array(b["pose"])) for b in data["static_boxes"]]
    statics += [fcl_shape(b["shape"], np.array(b["pose"])) for b in data.get("static_obstacles", [])]
    v1 = data["version"] == 1

    def shape_of(o: dict) -> dict:
        return {"type": "cylinder", "radius": o["radius"], "height": o["height"]} if v1 else o["shape"]

    shapes = {o["name"]: shape_of(o) for o in data["objects"]}
    where = {o["name"]: np.array(o["start_pose"]) for o in data["objects"]}
    if v1:  # version 1 poses are cylinder centres
        where = {n: _translation(T[:3, 3]) for n, T in where.items()}
    found = []
    for k, act in enumerate(data["actions"]):
        for m in act["motions"]:
            standing = [fcl_shape(shapes[n], T) for n, T in where.items() if n != m["held"]]
            held_shape = None
            if m["held"] is not None:
                held_shape = ({"type": "cylinder", **data["held"]} if v1 else m["held_shape"])
            for i, q in enumerate(np.array(m["path"])):
                links = arm.posed(q)
                if any(_hit(o, x) for _, o in links for x in statics + standing):
                    found.append((k, m["kind"], i, "arm"))
                    if first:
                        return found
                    continue
                if held_shape is None:
                    continue
                arm.urdf.update_cfg(dict(zip(r["joint_names"], q)))
                T = base @ arm.urdf.get_transform(r["tool_link"]) @ np.array(m["tool_T_object"])
                held = fcl_shape(held_shape, T)
                others = [o for link, o in links if link not in r["gripper_links"]]
                if any(_hit(held, x) for x in statics + standing + others):
                    found.append((k, m["kind"], i, "held"))
                    if first:
                        return found
            if m["held"] is not None:
                to = np.array(act["to_pose"])
                where[m["held"]] = _translation(to[:3, 3]) if v1 else to
    return found


def _translation(t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = t
    return T
