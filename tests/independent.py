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

    def __init__(self, urdf_path: Path | str, base_pose: np.ndarray, joint_names: list[str],
                 held: dict[str, float] | None = None) -> None:
        if str(urdf_path).startswith("package://"):  # a plan file (version 3) names it by package URI
            urdf_path = resolve_uri(str(urdf_path))
        self.urdf = load_urdf(Path(urdf_path), collision=True)
        self.base_pose = base_pose
        self.joint_names = joint_names
        self.held = dict(held or {})  # joints off the chain (a plan's robot.held_joints), mimic ones included

    def cfg(self, q: np.ndarray) -> dict[str, float]:
        """yourdfpy's configuration at q: the chain's joints, and the held ones it does not derive (mimic)."""
        own = set(self.urdf.actuated_joint_names)
        return {**{n: v for n, v in self.held.items() if n in own}, **dict(zip(self.joint_names, q))}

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

    @cached_property
    def _hulls(self) -> dict[str, np.ndarray]:
        """Convex-hull vertices (V, 3) of each collision geometry in its own frame: their posed bounds hold it."""
        return {name: np.asarray(mesh.convex_hull.vertices, float)
                for name, mesh in self.urdf.collision_scene.geometry.items()}

    def link_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Every link's pose (4, 4) in the URDF's root frame at q, by multiplying yourdfpy's parsed joints
        (origin, then a turn about or a slide along the axis) down the tree; ~10x faster than update_cfg's
        scene graph, and checked against it (`_geometry`). Joints neither in joint_names nor held stay at 0."""
        value = {**self.held, **dict(zip(self.joint_names, np.asarray(q, float)))}
        poses = {self.urdf.base_link: np.eye(4)}
        for j in self._joint_order:
            M = j.origin if j.origin is not None else np.eye(4)
            x = value.get(j.name, 0.0)
            if j.type in ("revolute", "continuous") and x != 0.0:
                M = M @ _turn(np.asarray(j.axis, float), x)
            elif j.type == "prismatic" and x != 0.0:
                M = M @ _translation(np.asarray(j.axis, float) / np.linalg.norm(j.axis) * x)
            poses[j.child] = poses[j.parent] @ M
        return poses

    @cached_property
    def _joint_order(self) -> list:
        """The URDF's joints, each after the joint that places its parent link."""
        joints, placed, order = list(self.urdf.robot.joints), {self.urdf.base_link}, []
        while joints:
            ready = [j for j in joints if j.parent in placed]
            if not ready:
                raise ValueError("URDF joints do not form a tree from the base link")
            order += ready
            placed |= {j.child for j in ready}
            joints = [j for j in joints if j not in ready]
        return order

    @cached_property
    def _geometry(self) -> list[tuple[str, str, np.ndarray]]:
        """(link, geometry name, geometry pose in its link's frame) per collision geometry, read from the
        scene graph at two configurations, the second one proving link_poses agrees with update_cfg."""
        scene = self.urdf.collision_scene

        def read(q: np.ndarray) -> list[tuple[str, str, np.ndarray]]:
            self.urdf.update_cfg(self.cfg(q))
            links = self.link_poses(q)
            out = []
            for node in scene.graph.nodes_geometry:
                T, geom = scene.graph[node]
                link = scene.graph.transforms.parents.get(node, node)
                out.append((link, geom, np.linalg.inv(links[link]) @ T))
            return out

        first, second = read(np.zeros(len(self.joint_names))), read(np.linspace(0.3, -0.9, len(self.joint_names)))
        for (link, _, a), (_, _, b) in zip(first, second):
            if not np.allclose(a, b, atol=1e-9):
                raise AssertionError(f"link_poses disagrees with yourdfpy's scene graph on {link}")
        return first

    def posed_bounds(self, q: np.ndarray) -> list[tuple[str, fcl.CollisionObject, np.ndarray, np.ndarray]]:
        """(link name, fcl object, world bounds min (3,), max (3,)) for every collision geometry at q."""
        links = self.link_poses(q)
        out = []
        for link, geom, offset in self._geometry:
            T = self.base_pose @ links[link] @ offset
            obj = self._models[geom]
            obj.setTransform(fcl.Transform(T[:3, :3], T[:3, 3]))
            v = self._hulls[geom] @ T[:3, :3].T + T[:3, 3]
            out.append((link, obj, v.min(axis=0), v.max(axis=0)))
        return out

    def tool_pose(self, q: np.ndarray, tool: str) -> np.ndarray:
        """World pose (4, 4) of link `tool` at q."""
        return self.base_pose @ self.link_poses(q)[tool]

    def posed(self, q: np.ndarray) -> list[tuple[str, fcl.CollisionObject]]:
        """(link name, fcl object) for every collision geometry at configuration q."""
        return [(link, obj) for link, obj, _, _ in self.posed_bounds(q)]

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
    arm = ReferenceArm(r["urdf"], base, r["joint_names"], r.get("held_joints"))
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
                arm.urdf.update_cfg(arm.cfg(q))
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


def _turn(axis: np.ndarray, angle: float) -> np.ndarray:
    """(4, 4) rotation by `angle` about a unit-or-not axis (Rodrigues)."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
    return T


def _translation(t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = t
    return T


def shape_bounds(shape: dict, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World bounds (min (3,), max (3,)) that hold a plan file's shape entry at `pose` (fcl_shape's conventions)."""
    R, t = np.asarray(pose, float)[:3, :3], np.asarray(pose, float)[:3, 3]
    kind = shape["type"]
    if kind == "mesh":
        v = np.asarray(shape["vertices"], float) @ R.T + t
        return v.min(axis=0), v.max(axis=0)
    if kind == "box":
        half = np.asarray(shape["size"], float) / 2.0
        yaw = np.deg2rad(shape.get("yaw_deg", 0.0))
        c, s = np.cos(yaw), np.sin(yaw)
        R = R @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    elif kind == "cylinder":
        half = np.array([shape["radius"], shape["radius"], shape["height"] / 2.0], float)
    else:
        half = np.full(3, float(shape["radius"]))
    ext = np.abs(R) @ half
    return t - ext, t + ext


NEAR = 0.02  # m: pairs farther apart than this are not measured by PlanReplay
SCAN_BELOW = 0.005  # m: segments whose closest sample is nearer than this get the fine scan


def penetration(a: fcl.CollisionObject, b: fcl.CollisionObject) -> float:
    """How deep two posed fcl objects cut into each other (0 if apart), from fcl's contacts."""
    req = fcl.CollisionRequest(num_max_contacts=16, enable_contact=True)
    res = fcl.CollisionResult()
    if fcl.collide(a, b, req, res) == 0:
        return 0.0
    return max([c.penetration_depth for c in res.contacts] + [1e-12])


class PlanReplay:
    """Replays a plan file (its JSON object, version 1 to 3) with yourdfpy + fcl objects made here, none of
    slrs' checking: every straight segment between waypoints sampled at resolution / `factor`, then scanned
    finely (`scan` samples) on both sides of the sample closest to anything. Self-contact is not checked.

    `deepest` is the deepest contact found (m) and where, `closest` the smallest distance (m); arm links
    and the carried object are checked against the statics and the standing objects, the carried one also
    against the arm's non-gripper links (not against the surfaces it stands on: resting there is allowed).
    """

    def __init__(self, plan: dict, factor: int = 16, scan: int = 32, urdf: Path | None = None) -> None:
        r = plan["robot"]
        self.arm = ReferenceArm(str(urdf or r["urdf"]), np.array(r["base_pose"]), r["joint_names"],
                                r.get("held_joints"))
        self.tool = r["tool_link"]
        self.gripper = set(r["gripper_links"])
        self.plan = plan
        self.factor, self.scan = factor, scan
        entries = [({"type": "box", "size": b["size"]}, b["pose"], b["name"]) for b in plan["static_boxes"]]
        entries += [(b["shape"], b["pose"], b["name"]) for b in plan.get("static_obstacles", [])]
        self.statics = [(fcl_shape(shape, np.array(pose)), *shape_bounds(shape, np.array(pose)), name)
                        for shape, pose, name in entries]
        self.v1 = plan["version"] == 1
        self.shapes = {o["name"]: ({"type": "cylinder", "radius": o["radius"], "height": o["height"]} if self.v1
                                   else o["shape"]) for o in plan["objects"]}
        self.deepest = (0.0, "")
        self.closest = np.inf

    def _pose(self, T: list) -> np.ndarray:
        T = np.array(T, dtype=float)
        return _translation(T[:3, 3]) if self.v1 else T  # version 1 poses are cylinder centres

    def _state(self, q: np.ndarray, standing: list[tuple], held: tuple | None) -> tuple[float, float]:
        """(closest distance, deepest penetration) at configuration q; pairs whose bounding boxes are
        more than NEAR apart count as NEAR apart (they are neither the closest approach nor touching)."""
        obstacles = [x[:3] for x in self.statics] + standing
        posed = self.arm.posed_bounds(q)
        near, deep = NEAR, 0.0

        def visit(obj, lo, hi, others) -> None:
            nonlocal near, deep
            if not others:
                return
            olo, ohi = np.array([x[1] for x in others]), np.array([x[2] for x in others])
            # Boxes more than NEAR apart along some axis hold shapes more than NEAR apart.
            within = ~(np.any(lo > ohi + NEAR, axis=1) | np.any(olo > hi + NEAR, axis=1))
            for k in np.nonzero(within)[0]:
                ob = others[k][0]
                d = fcl.distance(obj, ob, fcl.DistanceRequest(), fcl.DistanceResult())
                near = min(near, d)
                if d <= 0:
                    deep = max(deep, penetration(obj, ob))

        for _, obj, c, r in posed:
            visit(obj, c, r, obstacles)
        if held is not None:
            shape, tool_T_object = held
            T = self.arm.tool_pose(q, self.tool) @ tool_T_object
            obj = fcl_shape(shape, T)
            arm = [(o, c, r) for link, o, c, r in posed if link not in self.gripper]
            # Resting on a support is allowed: the carried object is not checked against what objects stand on.
            boards = [b[3] for b in self.statics if b[3].startswith("board")]
            supports = set(self.plan.get("support_surfaces") or boards)
            shelf = [x[:3] for x in self.statics if x[3] not in supports]
            visit(obj, *shape_bounds(shape, T), shelf + standing + arm)
        self.closest = min(self.closest, near)
        return near, deep

    def run(self) -> float:
        """The deepest contact (m) anywhere along the plan."""
        where = {o["name"]: self._pose(o["start_pose"]) for o in self.plan["objects"]}
        for k, act in enumerate(self.plan["actions"]):
            for m in act["motions"]:
                P = np.array(m["path"], dtype=float)
                held = None
                if m["held"]:
                    shape = {"type": "cylinder", **self.plan["held"]} if self.v1 else m["held_shape"]
                    held = (shape, np.array(m["tool_T_object"], dtype=float))
                standing = [(fcl_shape(self.shapes[n], T), *shape_bounds(self.shapes[n], T))
                            for n, T in where.items() if n != (m["held"] or "")]
                for i in range(max(len(P) - 1, 1)):
                    qa, qb = P[i], P[min(i + 1, len(P) - 1)]
                    t = np.linspace(0.0, 1.0, self.factor + 1)
                    near = [self._state(qa + s * (qb - qa), standing, held) for s in t]
                    j = int(np.argmin([n for n, _ in near]))
                    fine = []
                    if near[j][0] < SCAN_BELOW:  # close enough that a contact could hide between samples
                        lo, hi = t[max(j - 1, 0)], t[min(j + 1, len(t) - 1)]
                        fine = [self._state(qa + s * (qb - qa), standing, held)
                                for s in np.linspace(lo, hi, self.scan)]
                    deep = max(d for _, d in near + fine)
                    if deep > self.deepest[0]:
                        self.deepest = (deep, f"action {k + 1} {m['kind']} segment {i}")
                if m["held"]:
                    where[m["held"]] = self._pose(act["to_pose"])
        return self.deepest[0]
