"""Which objects block a failed action's motions: the set a re-plan has to clear together.

When an action's transit (or transfer) has no collision-free roadmap path, all
the solver knows for sure is that it fails among exactly those objects. On a
wide shelf that is weak: the re-plan moves one unrelated object elsewhere, the
occupancy differs, and the same action fails again, dozens of times (measured
on shelf_wide at 16 objects: one transit failed 286 times in 120 s).

`BlockerFinder` names the objects instead. It searches the roadmap ignoring the
objects, each edge costing its length plus a large penalty per object whose
SPITE volume (the arm's swept boxes, and the held object's while carrying)
meets it, so the path found is one crossing the fewest object volumes. Then it
checks that path's edges exactly against each of those objects alone, in
continuous time with the safety margin (the same EdgeValidator, so the checks
are counted and remembered): the objects that really collide with it are its
blockers. With them gone (and nothing new put in the way) that path is free.

The solver learns "o cannot move from p while any of these placements is
occupied" and its task planner clears them together before trying o again. That
is a generalisation, not a proof (another path might have needed fewer objects
moved), so the solver drops these constraints if they leave no plan.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from slrs.geometry.shapes import Placed
from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.motion import obstacles
from slrs.rearrange.problem import Problem
from slrs.roadmap.lazy import EdgeValidator
from slrs.spite.held_static import STATIC_HIT
from slrs.validity.collision import Held
from slrs.workspace import Workspace

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

PENALTY = 1e3  # cost of crossing one object's volume, in radians of path length (paths are a few radians)
STATIC_RETRIES = 4  # carrying: paths whose edges hit the shelf are dropped and searched again this often


class BlockerFinder:
    """Names the objects in the way of an action's transit or transfer (see the module doc).

    Needs a SPITE of the workspace for its volumes only (its arrangement is not used or changed):
    the edges an object at each placement meets are tabulated once per (placement, shape).
    """

    def __init__(self, ws: Workspace, problem: Problem, reach: Reachability, spite: Spite,
                 validator: EdgeValidator) -> None:
        self.ws, self.problem, self.reach, self.spite, self.validator = ws, problem, reach, spite, validator
        rm = ws.roadmap
        self.E, self.N = len(rm.edges), len(rm.nodes)
        self._len = rm.lengths
        rows = np.concatenate([rm.edges[:, 0], rm.edges[:, 1]])
        cols = np.concatenate([rm.edges[:, 1], rm.edges[:, 0]])
        self._entry = np.concatenate([np.arange(self.E), np.arange(self.E)])
        g = csr_matrix((self._entry + 1.0, (rows, cols)), shape=(self.N, self.N))
        self._indices, self._indptr = g.indices, g.indptr
        self._entry = (g.data - 1.0).astype(np.int64)
        self._static_hit = np.asarray(spite.vol.held_static[: self.E]) == STATIC_HIT
        self._tables: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self.searches = 0  # blocker searches run (their exact checks count in the validator)

    # -- per placement: what an object there meets ------------------------------------------

    def _table(self, p: int, shape: int) -> tuple[np.ndarray, np.ndarray]:
        """bool (E,) edges an object of `shape` at placement p meets: with the empty arm, and carrying."""
        key = (p, shape)
        if key not in self._tables:
            scene = self.ws.scene
            box = Placed(scene.shapes[shape], scene.object_pose(p, shape)).aabb()
            m = self.ws.motion.margin
            blk = self.spite.blocked_by_box(box + np.array([[-m, -m, -m], [m, m, m]]))
            arm = np.zeros(self.E, dtype=bool)
            arm[blk.arm[blk.arm < self.E]] = True
            carry = arm.copy()
            carry[blk.held[blk.held < self.E]] = True
            self._tables[key] = (arm, carry)
        return self._tables[key]

    def _meets(self, arr: Arrangement, skip: int, carrying: bool) -> dict[int, np.ndarray]:
        """Per object (not `skip`): the edges its volume meets."""
        shapes = self.problem.shapes
        return {j: self._table(arr[j], shapes[j])[1 if carrying else 0] for j in range(len(arr)) if j != skip}

    # -- the search --------------------------------------------------------------------------

    def _dijkstra(self, w: np.ndarray, sources: list[int]) -> tuple[np.ndarray, np.ndarray]:
        g = csr_matrix((np.maximum(w, 1e-12)[self._entry], self._indices, self._indptr), shape=(self.N, self.N))
        dist, pred, _ = dijkstra(g, indices=sources, return_predecessors=True, min_only=True)
        return dist, pred

    @staticmethod
    def _walk(pred: np.ndarray, b: int) -> list[int]:
        path = [b]
        while pred[path[-1]] >= 0:
            path.append(int(pred[path[-1]]))
        return path[::-1]

    def _weights(self, meets: dict[int, np.ndarray], carrying: bool, dropped: np.ndarray) -> np.ndarray:
        count = np.zeros(self.E)
        for m in meets.values():
            count += m
        w = self._len + PENALTY * count
        if carrying:
            w[self._static_hit] = np.inf
        w[dropped] = np.inf
        return w

    def _attribute(self, edges: list[int], objects: dict[int, Placed], meets: dict[int, np.ndarray],
                   held: bool | Held) -> int:
        """Bitmask of the objects (indices) colliding, exactly, with some of `edges`."""
        out = 0
        e = np.asarray(edges, dtype=np.int64)
        for j, m in meets.items():
            mine = e[m[e]]
            if len(mine) and not self.validator.edges_free(mine, [objects[j]], held).all():
                out |= 1 << j
        return out

    def _placements(self, arr: Arrangement, objs: int) -> int:
        return sum(1 << arr[j] for j in range(len(arr)) if (objs >> j) & 1)

    def transit(self, arr: Arrangement, robot: int, o: int) -> int:
        """Placements whose objects block the empty arm's least-blocked way from `robot` in to a free
        pick grasp of o (0 if none is found)."""
        rm = self.ws.roadmap
        picks = [int(g) for g in self.reach.object_grasps(o, arr[o], arr)]
        if not picks:
            return 0
        self.searches += 1
        meets = self._meets(arr, o, carrying=False)
        w = self._weights(meets, False, np.zeros(self.E, dtype=bool))
        dist, pred = self._dijkstra(w, [int(robot)])
        best, path = np.inf, None
        for g in picks:
            pre, gr = int(rm.pregrasp_node[g]), int(rm.grasp_node[g])
            cost = dist[pre] + w[rm.edge_of(pre, gr)]
            if cost < best:
                best, path = cost, self._walk(pred, pre) + [gr]
        if path is None or not np.isfinite(best):
            return 0
        edges = [rm.edge_of(u, v) for u, v in zip(path[:-1], path[1:])]
        placed = dict(zip([j for j in range(len(arr)) if j != o], obstacles(self.ws, self.problem, arr, o)))
        return self._placements(arr, self._attribute(edges, placed, meets, False))

    def transfer(self, arr: Arrangement, o: int, to: int) -> int:
        """Placements whose objects block the least-blocked way of carrying o from a free pick grasp to a
        free place grasp at `to` holding it the same way (and the retreat after); 0 if none is found."""
        rm, grasps = self.ws.roadmap, self.ws.grasps
        picks = [int(g) for g in self.reach.object_grasps(o, arr[o], arr)]
        places = [int(g) for g in self.reach.object_grasps(o, to, arr, carrying=True)]
        if not picks or not places:
            return 0
        self.searches += 1
        meets = self._meets(arr, o, carrying=True)
        arm_meets = self._meets(arr, o, carrying=False)
        placed = dict(zip([j for j in range(len(arr)) if j != o], obstacles(self.ws, self.problem, arr, o)))
        dropped = np.zeros(self.E, dtype=bool)
        for _ in range(STATIC_RETRIES):
            w = self._weights(meets, True, dropped)
            best: tuple[float, list[int], int] | None = None
            for key in dict.fromkeys(grasps.held_key(g) for g in picks):
                mine = [g for g in picks if grasps.held_key(g) == key]
                theirs = [g for g in places if grasps.held_key(g) == key]
                if not theirs:
                    continue
                src = [int(rm.pregrasp_node[g]) for g in mine]
                dist, pred = self._dijkstra(w, src)
                out_cost = {int(rm.pregrasp_node[g]): w[rm.edge_of(int(rm.grasp_node[g]), int(rm.pregrasp_node[g]))]
                            for g in mine}
                for g2 in theirs:
                    pre2, gr2 = int(rm.pregrasp_node[g2]), int(rm.grasp_node[g2])
                    path = self._walk(pred, pre2)
                    cost = dist[pre2] + w[rm.edge_of(pre2, gr2)] + out_cost.get(path[0], np.inf)
                    if np.isfinite(cost) and (best is None or cost < best[0]):
                        g = next(x for x in mine if int(rm.pregrasp_node[x]) == path[0])
                        best = (float(cost), [int(rm.grasp_node[g])] + path + [gr2], g)
            if best is None:
                return 0
            _, path, g = best
            edges = [rm.edge_of(u, v) for u, v in zip(path[:-1], path[1:])]
            held = self.ws.held_of(g)
            static = self.validator.edges_free(np.asarray(edges), [], held)
            if static.all():
                break
            dropped[np.asarray(edges)[~static]] = True
        else:
            return 0
        objs = self._attribute(edges, placed, meets, held)
        retreat = rm.edge_of(path[-1], path[-2]) if len(path) > 1 else None
        if retreat is not None:  # the empty arm backs out of the placed object's grasp among the others
            objs |= self._attribute([retreat], placed, arm_meets, False)
        return self._placements(arr, objs)
