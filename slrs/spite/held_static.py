"""The held object against what never moves (the static obstacles and the arm itself), resolved once per build.

The roadmap was validated without a held object, so a transfer edge may make
the held part graze the shelf or the arm. Boxes alone answer "maybe" for a
third of the edges; these answers never change with the arrangement, so they
are settled here, per element (edge or node) and way of holding:

- a volume sample whose inflated held box meets no static box grown by the
  safety margin (or non-gripper arm box, in that body's frame) is free around it;
- otherwise fcl gives the distance d from the held object to that obstacle at
  the sample; d greater than the bound on how far any point of the held object
  moves (relative to the obstacle) within half a volume step either side, plus
  the margin, proves the whole stretch free in continuous time with the margin
  kept (the margin is ws.motion's: none from the surfaces objects stand on, nor
  from the arm, where only contact counts);
- a collision at a sample makes the element STATIC_HIT;
- what the samples leave undecided (an object carried 2 mm above its board, a
  motion that starts or ends beside a post) is asked of the continuous-time
  motion checker (ws.motion, held object only, against the statics and the arm):
  the very question and checker the planner's exact edge checks use
  (slrs.roadmap.lazy.EdgeValidator), so its "free" is STATIC_FREE and its "not
  free" is STATIC_HIT. Only several ways of holding that disagree leave an
  element STATIC_UNKNOWN.

STATIC_HIT means "never free while holding, whatever the objects do" (INVALID
when holding).
"""

from __future__ import annotations

import fcl
import numpy as np

from slrs.geometry.fcl_objects import fcl_transform
from slrs.geometry.obb import obbs_overlap
from slrs.validity.collision import Held
from slrs.validity.sweep import Parts
from slrs.workspace import Workspace

STATIC_FREE, STATIC_UNKNOWN, STATIC_HIT = 0, 1, 2


class HeldStatic:
    """fcl objects for every way of holding an object, the static obstacles and the arm bodies a held
    object must not touch. A status holds for all ways of holding (the labels share it): FREE only if
    free with each, HIT only if colliding with each.

    `parts` ends with the held part, whose frame is `tool_T_part` in the tool frame
    (slrs.spite.volumes.held_part)."""

    def __init__(self, ws: Workspace, parts: Parts, pad: float, tool_T_part: np.ndarray) -> None:
        self.pad = pad
        self.held_frame = int(parts.frame[-1])
        self.tool_offset = parts.offset[-1] @ np.linalg.inv(tool_T_part)  # tool link in the held part's frame
        self.kinds = []
        self.held = ws.held_kinds()
        self.motion = ws.motion
        self.nodes, self.edges = ws.roadmap.nodes, ws.roadmap.edges
        for k in self.held:
            c, R, h = k.shape.local_box()
            self.kinds.append((k.shape.collision_object(), k.shape, k.tool_T_object, c, R, h))
        self.shelf = []
        margin, supports = ws.motion.margin, ws.motion.supports
        for b in ws.scene.statics:
            c, R, h = b.obb()
            self.shelf.append((b.collision_object(), c, R, h, 0.0 if b.name in supports else margin))
        robot = ws.robot
        self.bodies = []
        for i in np.nonzero(~ws.checker.held_excluded)[0]:
            body = robot.bodies[i]
            self.bodies.append((body.collision_object(), int(body.frame),
                                body.offset, body.obb_centre, body.obb_rot, body.obb_half))

    def frames(self) -> list[int]:
        """FK frames of the arm bodies checked (their relative motion bounds are needed per frame)."""
        return sorted({f for _, f, *_ in self.bodies})

    def resolve(self, F: np.ndarray, world_bound: np.ndarray, rel_bound: dict[int, np.ndarray],
                owner: np.ndarray, el: np.ndarray) -> np.ndarray:
        """(len(el),) int8 status of the batch's elements `el` (edges 0..E-1, then nodes) from its samples'
        FK frames F (n, dof+1, 4, 4), then the continuous-time checker for what the samples leave open.

        world_bound (n,): how far any point of a held object moves within half a step either side
        of the sample; rel_bound[f] (n,): the same relative to FK frame f. owner (n,): element of each
        sample, 0-based within the batch.
        """
        k = self.sampled(F, world_bound, rel_bound, owner, len(el))
        for i, held in enumerate(self.held):
            self.settle_motions(k[i], el, held)
        return np.where((k == STATIC_FREE).all(axis=0), STATIC_FREE,
                        np.where((k == STATIC_HIT).all(axis=0), STATIC_HIT, STATIC_UNKNOWN)).astype(np.int8)

    def settle_motions(self, status: np.ndarray, el: np.ndarray, held: Held) -> None:
        """Decide the STATIC_UNKNOWN elements of one way of holding with ws.motion, in place.

        An edge is its straight motion, a node the motion that stays there (one configuration)."""
        todo = np.flatnonzero(status == STATIC_UNKNOWN)
        if len(todo) == 0:
            return
        E = len(self.edges)
        e = el[todo]
        is_edge = e < E
        ends = np.empty((len(e), 2), np.int64)
        ends[is_edge] = self.edges[e[is_edge]]
        ends[~is_edge] = (e[~is_edge] - E)[:, None]
        free = self.motion.segments_free(self.nodes[ends[:, 0]], self.nodes[ends[:, 1]], None, held, held_only=True)
        status[todo] = np.where(free, STATIC_FREE, STATIC_HIT)

    def sampled(self, F: np.ndarray, world_bound: np.ndarray, rel_bound: dict[int, np.ndarray],
                owner: np.ndarray, n_el: int) -> np.ndarray:
        """(kinds, n_el) int8 status per way of holding from the samples alone (see resolve)."""
        n = len(F)
        tool = F[:, self.held_frame] @ self.tool_offset
        per_kind = []
        for obj, shape, tool_T_object, bc, br, bh in self.kinds:
            T = tool @ tool_T_object  # the object's frame
            G = T @ shape.geometry_pose(np.eye(4))  # where its fcl geometry sits
            ch = np.einsum("nij,j->ni", T[:, :3, :3], bc) + T[:, :3, 3]
            Rh = T[:, :3, :3] @ br
            status = np.zeros(n, np.int8)
            for sobj, c, R, half, m in self.shelf:
                near = obbs_overlap(ch, Rh, bh + world_bound[:, None], np.broadcast_to(c, (n, 3)),
                                    np.broadcast_to(R, (n, 3, 3)), np.broadcast_to(half + self.pad + m, (n, 3)))
                self._settle(obj, sobj, G, np.nonzero(near)[0], world_bound + m, status)
            for bobj, f, off, c, R, half in self.bodies:
                Tb = F[:, f] @ off
                Cb = np.einsum("nij,j->ni", Tb[:, :3, :3], c) + Tb[:, :3, 3]
                near = obbs_overlap(ch, Rh, bh + rel_bound[f][:, None], Cb, Tb[:, :3, :3] @ R,
                                    np.broadcast_to(half + self.pad, (n, 3)))
                self._settle(obj, bobj, G, np.nonzero(near)[0], rel_bound[f], status, Tb)
            out = np.zeros(n_el, np.int8)
            np.maximum.at(out, owner, status)
            per_kind.append(out)
        return np.stack(per_kind)

    def _settle(self, held: fcl.CollisionObject, obj: fcl.CollisionObject, G: np.ndarray, idx: np.ndarray,
                bound: np.ndarray, status: np.ndarray, Tb: np.ndarray | None = None) -> None:
        """fcl distance at each candidate sample: free if it exceeds the motion bound, hit if they touch."""
        for i in idx:
            if status[i] == STATIC_HIT:
                continue
            held.setTransform(fcl_transform(G[i]))
            if Tb is not None:
                obj.setTransform(fcl_transform(Tb[i]))
            d = fcl.distance(held, obj, fcl.DistanceRequest(), fcl.DistanceResult())
            if d <= 0.0 and fcl.collide(held, obj, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                status[i] = STATIC_HIT
            elif d <= bound[i] + self.pad:
                status[i] = STATIC_UNKNOWN

