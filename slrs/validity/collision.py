"""Exact collision checking of the arm with python-fcl, batched over configurations.

Every robot body (a URDF link's collision mesh) is tested against the static
obstacles (the shelf's boxes and any other shapes), against the movable
objects (each with its own shape and pose), against the other bodies (minus
the pairs that can never or always touch), and a held object is tested like
one more body. A vectorised oriented-box prefilter (exact separating axes)
decides which pairs fcl has to look at, which is what keeps batches fast:
most (configuration, body, obstacle) triples are far apart.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import fcl
import numpy as np

from slrs.geometry.fcl_objects import fcl_transform
from slrs.geometry.obb import obb_aabb, obb_world, obbs_meet_box, pack_obbs
from slrs.geometry.shapes import Cylinder, Placed, Shape
from slrs.model.robot import Robot, srdf_disabled_pairs
from slrs.validity.interpolation import edge_steps, interpolate_many

Objects = np.ndarray | Sequence[Placed] | None  # (M, 3) centres of default-shape objects, or placed shapes


@dataclass(frozen=True)
class Held:
    """An object carried in the gripper: its shape (as collision-checked) and its pose relative to the tool link."""

    shape: Shape
    tool_T_object: np.ndarray  # (4,4)

    @property
    def cylinder(self) -> Shape:
        """The held shape (the name from when every object was a cylinder)."""
        return self.shape


def held_or_none(held: bool | Held | None, default: Held) -> Held | None:
    """A carrying argument as a Held: None for the empty arm (False/None), `default` for True."""
    if held is None or isinstance(held, (bool, np.bool_)):
        return default if held else None
    return held


def _object_transform(T: np.ndarray) -> fcl.Transform:
    """fcl transform of a movable object's geometry: a pure translation when it is not rotated."""
    if T[0, 0] == 1.0 and T[1, 1] == 1.0 and T[2, 2] == 1.0:
        return fcl.Transform(T[:3, 3])
    return fcl_transform(T)


class CollisionChecker:
    """Exact collision queries for one robot in one static environment.

    Movable objects are passed per call, as placed shapes (or as an (M, 3) array of
    centres of `default_shape` objects, upright and unrotated), so the checker holds
    no arrangement state and can be shared freely.

    Its fcl objects are public for the checkers built on it (slrs.validity.continuous): `body_objects`
    (one per robot body, in the link frame), `static_objects` (posed) with their bounds `static_aabbs`,
    and `held_object(held)`; they are moved with setTransform before every use.
    """

    def __init__(self, robot: Robot, statics: Sequence[Placed], default_shape: Shape | None = None,
                 gripper_links: list[str] | None = None, home: np.ndarray | None = None) -> None:
        self.robot = robot
        self.statics = list(statics)
        self.default_shape = Cylinder(0.02, 0.12) if default_shape is None else default_shape
        self.body_objects: list[fcl.CollisionObject] = [b.collision_object() for b in robot.bodies]
        self.static_objects: list[fcl.CollisionObject] = [ob.collision_object() for ob in self.statics]
        self.static_aabbs = np.stack([b.aabb() for b in self.statics]) if self.statics else np.zeros((0, 2, 3))
        # One fcl object per movable shape (moved to each pose in turn), and per held shape.
        self._movable: dict[Shape, fcl.CollisionObject] = {}
        self._held_objects: dict[Shape, fcl.CollisionObject] = {}
        self.body_names = [b.link for b in robot.bodies]
        if gripper_links is None:
            last = max(b.frame for b in robot.bodies)
            gripper_links = [b.link for b in robot.bodies if b.frame == last]
        self.held_excluded = np.array([b.link in gripper_links for b in robot.bodies])
        self.self_pairs = self._self_pairs(np.zeros(robot.dof) if home is None else np.asarray(home, dtype=float))

    # -- set-up -----------------------------------------------------------------------------

    def _self_pairs(self, home: np.ndarray) -> np.ndarray:
        """Body pairs worth checking: not on the same or adjacent frames, not SRDF-disabled,
        and not already touching in the home configuration (those touch by design).

        Sets `srdf_pairs`: the pairs left out only because the SRDF disables them. An SRDF's "never in
        collision" comes from sampling and can be wrong; slrs.validity.srdf_check verifies them on a
        roadmap, and `check_pairs` brings back those it finds in contact."""
        bodies = self.robot.bodies
        disabled = srdf_disabled_pairs(self.robot.urdf_path)
        cand: list[tuple[int, int]] = []
        srdf: list[tuple[int, int]] = []
        for i in range(len(bodies)):
            for j in range(i + 1, len(bodies)):
                if abs(bodies[i].frame - bodies[j].frame) <= 1:
                    continue
                (srdf if frozenset((bodies[i].link, bodies[j].link)) in disabled else cand).append((i, j))
        T = self.robot.body_poses(home[None])[0]

        def apart(pairs: list[tuple[int, int]]) -> np.ndarray:
            arr = np.array(pairs, dtype=int).reshape(-1, 2)
            if len(arr):
                arr = arr[~np.array([self._pair_hit(T, i, j) for i, j in arr])]
            return arr

        self.srdf_pairs = apart(srdf)
        return apart(cand)

    def check_pairs(self, pairs: np.ndarray) -> None:
        """Check these body pairs (K, 2) for self-contact from now on (SRDF-disabled pairs found touching)."""
        pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        have = {tuple(p) for p in self.self_pairs.tolist()}
        new = [p for p in pairs.tolist() if tuple(p) not in have]
        if new:
            self.self_pairs = np.concatenate([self.self_pairs, np.array(new, dtype=int)])
        keep = [p for p in self.srdf_pairs.tolist() if p not in pairs.tolist()]
        self.srdf_pairs = np.array(keep, dtype=int).reshape(-1, 2)

    def _pair_hit(self, T: np.ndarray, i: int, j: int) -> bool:
        a, b = self.body_objects[i], self.body_objects[j]
        a.setTransform(fcl_transform(T[i]))
        b.setTransform(fcl_transform(T[j]))
        return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0

    # -- geometry helpers -----------------------------------------------------------------

    def body_obbs(self, Tb: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World OBBs of every body at every configuration: centres (N,B,3), rots (N,B,3,3), halves (N,B,3)."""
        n, nb = Tb.shape[:2]
        cs, rs, hs = [], [], []
        for k, b in enumerate(self.robot.bodies):
            c, r, h = obb_world(Tb[:, k], b.obb_centre, b.obb_rot, b.obb_half)
            cs.append(c)
            rs.append(r)
            hs.append(h)
        return np.stack(cs, 1), np.stack(rs, 1), np.stack(hs, 1)

    def held_object(self, held: Held) -> fcl.CollisionObject:
        """The fcl object of a held shape (one per shape, moved to each pose in turn)."""
        if held.shape not in self._held_objects:
            self._held_objects[held.shape] = held.shape.collision_object()
        return self._held_objects[held.shape]

    def _movable_object(self, shape: Shape) -> fcl.CollisionObject:
        if shape not in self._movable:
            self._movable[shape] = shape.collision_object()
        return self._movable[shape]

    def placed(self, objects: Objects) -> list[Placed]:
        """The objects argument of every query as placed shapes: a list of Placed as is, (M, 3) centres as
        upright, unrotated `default_shape` objects."""
        if objects is None:
            return []
        if isinstance(objects, np.ndarray) or (len(objects) and not isinstance(objects[0], Placed)):
            out = []
            for c in np.asarray(objects, dtype=float).reshape(-1, 3):
                T = np.eye(4)
                T[:3, 3] = c
                out.append(Placed(self.default_shape, T))
            return out
        return list(objects)

    def _object_obstacles(self, objects: Objects) -> list[tuple[np.ndarray, fcl.CollisionObject, np.ndarray]]:
        """(AABB, fcl object, geometry pose) of every movable object."""
        return [(o.aabb(), self._movable_object(o.shape), o.shape.geometry_pose(o.pose)) for o in self.placed(objects)]

    @staticmethod
    def _held_obbs(held: Held, held_T: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World bounding boxes of the held shape at frames held_T (N, 4, 4): centres, rotations, half extents (3,)."""
        c, R, h = held.shape.local_box()
        C, Rw = held_T[:, :3, 3], held_T[:, :3, :3]
        if np.any(c != 0.0):
            C = np.einsum("nij,j->ni", Rw, c) + C
        if not np.array_equal(R, np.eye(3)):
            Rw = Rw @ R
        return C, Rw, h

    # -- queries ------------------------------------------------------------------------------

    def configs_free(self, Q: np.ndarray, objects: Objects = None, held: Held | None = None,
                     check_self: bool = True, check_static: bool = True) -> np.ndarray:
        """Which configurations (N, dof) are collision-free: bool (N,).

        objects: the movable objects (placed shapes, or (M, 3) centres of default-shape objects;
        may be empty); held: an object in the gripper.
        """
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        n = Q.shape[0]
        free = np.ones(n, dtype=bool)
        if n == 0:
            return free
        Tb = self.robot.body_poses(Q)
        C, R, H = self.body_obbs(Tb)
        nb = Tb.shape[1]
        packed = pack_obbs(C.reshape(-1, 3), R.reshape(-1, 3, 3), H.reshape(-1, 3), np.float64)
        obstacles: list[tuple[np.ndarray, fcl.CollisionObject, np.ndarray | None]] = []
        if check_static:
            obstacles += [(self.static_aabbs[i], o, None) for i, o in enumerate(self.static_objects)]
        obstacles += self._object_obstacles(objects)
        held_T = None
        if held is not None:
            tool_T = self.robot.tool_pose(Q)
            held_T = tool_T @ held.tool_T_object
        for aabb, obj, pose in obstacles:
            if pose is not None:
                obj.setTransform(_object_transform(pose))
            hit = obbs_meet_box(packed, aabb).reshape(n, nb)
            for i, k in zip(*np.nonzero(hit & free[:, None])):
                if not free[i]:
                    continue
                body = self.body_objects[k]
                body.setTransform(fcl_transform(Tb[i, k]))
                if fcl.collide(body, obj, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                    free[i] = False
            if held is not None and held_T is not None:
                self._held_vs(held_T, held, obj, aabb, free)
        if check_self and len(self.self_pairs):
            self._self_check(Tb, free, C, R, H)
        if held is not None and held_T is not None and check_self:
            self._held_vs_bodies(Tb, held_T, held, free, C, R, H)
        return free

    def _held_vs(self, held_T: np.ndarray, held: Held, obj: fcl.CollisionObject, aabb: np.ndarray,
                 free: np.ndarray) -> None:
        hc, hr, half = self._held_obbs(held, held_T)
        hit = obbs_meet_box(pack_obbs(hc, hr, np.broadcast_to(half, (len(held_T), 3)), np.float64), aabb)
        cyl = self.held_object(held)
        for i in np.nonzero(hit & free)[0]:
            cyl.setTransform(fcl_transform(held.shape.geometry_pose(held_T[i])))
            if fcl.collide(cyl, obj, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                free[i] = False

    def _held_vs_bodies(self, Tb: np.ndarray, held_T: np.ndarray, held: Held, free: np.ndarray,
                        C: np.ndarray, R: np.ndarray, H: np.ndarray) -> None:
        cyl = self.held_object(held)
        hc, hr, half = self._held_obbs(held, held_T)
        ext = np.einsum("nij,j->ni", np.abs(hr), half)
        hbox = np.stack([hc - ext, hc + ext], 1)
        for k in np.nonzero(~self.held_excluded)[0]:
            bb = obb_aabb(C[:, k], R[:, k], H[:, k])
            near = np.all((bb[:, 0] <= hbox[:, 1]) & (bb[:, 1] >= hbox[:, 0]), axis=1) & free
            for i in np.nonzero(near)[0]:
                cyl.setTransform(fcl_transform(held.shape.geometry_pose(held_T[i])))
                body = self.body_objects[k]
                body.setTransform(fcl_transform(Tb[i, k]))
                if fcl.collide(body, cyl, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                    free[i] = False

    def _self_check(self, Tb: np.ndarray, free: np.ndarray, C: np.ndarray, R: np.ndarray, H: np.ndarray) -> None:
        bb = obb_aabb(C.reshape(-1, 3), R.reshape(-1, 3, 3), H.reshape(-1, 3)).reshape(C.shape[0], C.shape[1], 2, 3)
        a, b = self.self_pairs[:, 0], self.self_pairs[:, 1]
        near = np.all((bb[:, a, 0] <= bb[:, b, 1]) & (bb[:, a, 1] >= bb[:, b, 0]), axis=-1)  # (N, P)
        near &= free[:, None]
        for i, p in zip(*np.nonzero(near)):
            if free[i] and self._pair_hit(Tb[i], a[p], b[p]):
                free[i] = False

    def edges_free(self, Qa: np.ndarray, Qb: np.ndarray, resolution: float, objects: Objects = None,
                   held: Held | None = None, check_self: bool = True, check_static: bool = True,
                   chunk: int = 20_000) -> np.ndarray:
        """Which straight-line edges Qa[i] -> Qb[i] are free at every intermediate: bool (E,)."""
        Qa, Qb = np.atleast_2d(Qa), np.atleast_2d(Qb)
        ok = np.ones(len(Qa), dtype=bool)
        steps = edge_steps(Qa, Qb, resolution) + 1
        # Chunk by edges so the intermediates of one chunk stay around `chunk` configurations.
        bounds = np.searchsorted(np.cumsum(steps), np.arange(chunk, steps.sum() + chunk, chunk))
        lo = 0
        for hi in np.unique(np.concatenate([bounds + 1, [len(Qa)]])):
            hi = min(int(hi), len(Qa))
            if hi <= lo:
                continue
            Q, owner = interpolate_many(Qa[lo:hi], Qb[lo:hi], resolution)
            f = self.configs_free(Q, objects, held, check_self, check_static)
            bad = np.unique(owner[~f])
            ok[lo + bad] = False
            lo = hi
        return ok
