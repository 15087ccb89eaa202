"""The reachability constraints as bitmasks, for searches that generate many moves, and an admissible
lower bound on the number of actions a plan still needs.

A move takes object o from where it stands to its goal or to a free buffer
placement; it is possible (as far as reachability goes) when some pick grasp at
o's placement and some place grasp at the target are blocked by none of the
other objects. With placements as bits of an int, "blocked by none" is one AND
per grasp, which keeps a best-first search over arrangements cheap.

The lower bound (`lower_bound`) counts, for an arrangement:

- every object not at its goal (each needs at least one action);
- one more action per cycle in a set of vertex-disjoint cycles of the
  precedence graph: b must move before a when b stands on a's goal, or b's
  placement alone blocks every pick grasp of a where a stands or every place
  grasp at a's goal; and a must move before b when b's goal alone blocks them.
  If every object of a cycle moved exactly once, each would have to move before
  itself, so one of them moves at least twice;
- two more actions per object at its goal that alone blocks such a grasp of an
  object not at its goal (it has to leave and come back).

`blocking_estimate` is its inadmissible companion, for guiding the search where
the bound is flat: for every object not at its goal, the cheapest pick grasp
where it stands and place grasp at its goal (objects at their goal in the way
costing most), and then two actions for every object at its goal standing in
one of those grasps and half an action for every other object in the way. It
counts objects that block together (no single one alone) and so sees progress
the bound does not, at the price of sometimes overestimating.
"""

from __future__ import annotations

import numpy as np

from slrs.rearrange.constraints import Arrangement, Reachability


def _masks(table: np.ndarray) -> list[int]:
    """Per grasp, the placements whose object blocks it (any shape: exact for one-shape scenes,
    conservative with several)."""
    t = np.asarray(table.any(axis=2) if table.ndim == 3 else table)
    return [sum(1 << int(p) for p in np.flatnonzero(row)) for row in t]


class TaskModel:
    """Bitmask view of one problem's reachability tables (same mode as the given Reachability)."""

    def __init__(self, reach: Reachability) -> None:
        self.goal = reach.goal
        self.n = len(reach.goal)
        self.pick = _masks(reach.pick_table)
        self.place = _masks(reach.place_table)
        self.P = reach.pick_table.shape[1]  # grasps of any shape: exact for the one-shape scenes
        self.of = [[int(g) for g in reach.grasps.of_placement(p)] for p in range(self.P)]
        full = (1 << self.P) - 1
        self.alone_pick, self.alone_place = [], []  # placements that by themselves block every grasp
        for p in range(self.P):
            a = b = full if self.of[p] else 0
            for g in self.of[p]:
                a &= self.pick[g]
                b &= self.place[g]
            self.alone_pick.append(a)
            self.alone_place.append(b)

    @staticmethod
    def occupancy(arr: Arrangement) -> int:
        m = 0
        for p in arr:
            m |= 1 << p
        return m

    def can_pick(self, p: int, occ: int) -> bool:
        """Some grasp at p is blocked by no placement in `occ` (empty arm)."""
        return any(not self.pick[g] & occ for g in self.of[p])

    def can_place(self, p: int, occ: int) -> bool:
        """p is free and some grasp at p is blocked by no placement in `occ` (carrying)."""
        return not (occ >> p) & 1 and any(not self.place[g] & occ for g in self.of[p])

    def moves(self, arr: Arrangement) -> list[tuple[int, int]]:
        """Every (object, target) move reachability allows: to its goal, or to a free placement."""
        occ_all = self.occupancy(arr)
        out = []
        for o in range(self.n):
            occ = occ_all & ~(1 << arr[o])
            if not self.can_pick(arr[o], occ):
                continue
            for to in range(self.P):
                if to != arr[o] and self.can_place(to, occ):
                    out.append((o, to))
        return out

    def blocking_estimate(self, arr: Arrangement) -> float:
        """Inadmissible estimate of the actions still needed (see the module doc); 0 at the goal."""
        goal = self.goal
        occ = at_goal = 0
        for j, p in enumerate(arr):
            occ |= 1 << p
            if p == goal[j]:
                at_goal |= 1 << p
        must, soft, mis = 0, 0.0, 0
        for a in range(self.n):
            if arr[a] == goal[a]:
                continue
            mis += 1
            occ_a = occ & ~(1 << arr[a])
            for p, masks in ((arr[a], self.pick), (goal[a], self.place)):
                best, best_m = -1.0, 0
                for g in self.of[p]:
                    m = masks[g] & occ_a
                    c = 2 * (m & at_goal).bit_count() + 0.5 * (m & ~at_goal).bit_count()
                    if best < 0 or c < best:
                        best, best_m = c, m
                        if c == 0:
                            break
                must |= best_m & at_goal
                soft += 0.5 * (best_m & ~at_goal).bit_count()
            if (occ_a >> goal[a]) & 1:
                soft += 0.5
        return mis + 2 * must.bit_count() + soft

    def lower_bound(self, arr: Arrangement) -> int:
        """Admissible: no plan from `arr` (under these constraints) has fewer actions. See the module doc.

        Called for every successor an A* generates (most of the task searches' time), so the precedence
        graph is built from bitmasks: per object not at its goal, only the placements that alone block it
        are visited, not every other object."""
        goal, ap, al = self.goal, self.alone_pick, self.alone_place
        mis = [i for i in range(self.n) if arr[i] != goal[i]]
        if not mis:
            return 0
        at: dict[int, int] = {}  # placement -> index in mis of the object standing there
        goal_at: dict[int, int] = {}  # placement -> index in mis of the object whose goal it is
        cells = goals = blocks = 0
        for k, b in enumerate(mis):
            at[arr[b]], goal_at[goal[b]] = k, k
            cells |= 1 << arr[b]
            goals |= 1 << goal[b]
        done = 0  # placements of the objects at their goal
        for j in range(self.n):
            if arr[j] == goal[j]:
                done |= 1 << arr[j]
        succ = [0] * len(mis)  # bit k of succ[kb]: mis[kb] must move before mis[k]
        for ka, a in enumerate(mis):
            blk = ap[arr[a]] | al[goal[a]]
            blocks |= blk
            kb = at.get(goal[a])
            if kb is not None:  # standing on a's goal
                succ[kb] |= 1 << ka
            m = blk & cells & ~(1 << arr[a])  # standing where it alone blocks a
            while m:
                low = m & -m
                succ[at[low.bit_length() - 1]] |= 1 << ka
                m ^= low
            m = blk & goals & ~(1 << goal[a])  # its goal alone blocks a
            while m:
                low = m & -m
                succ[ka] |= 1 << goal_at[low.bit_length() - 1]
                m ^= low
        # an object at its goal that alone blocks one not at its goal leaves and comes back
        extra = 2 * (blocks & done).bit_count()
        return len(mis) + disjoint_cycles(succ) + extra


def bits(x: int) -> list[int]:
    """The indices of the set bits of x (a placement or object bitmask), lowest first."""
    out = []
    while x:
        low = x & -x
        out.append(low.bit_length() - 1)
        x ^= low
    return out


def _closure(start: int, edges: list[int], alive: int) -> int:
    """Vertices reachable from the set `start` in one or more steps along `edges` (bitmask rows), within `alive`."""
    seen, frontier = 0, start
    while frontier:
        nxt = 0
        while frontier:
            low = frontier & -frontier
            nxt |= edges[low.bit_length() - 1]
            frontier ^= low
        frontier = nxt & alive & ~seen
        seen |= frontier
    return seen


def _peel(alive: int, edges: list[int]) -> int:
    """`alive` without, repeatedly, the vertices none of whose `edges` (bitmask rows) lead to an alive vertex."""
    while True:
        keep, x = 0, alive
        while x:
            low = x & -x
            if edges[low.bit_length() - 1] & alive:
                keep |= low
            x ^= low
        if keep == alive:
            return alive
        alive = keep


def disjoint_cycles(succ: list[int]) -> int:
    """A count of vertex-disjoint cycles of a small digraph (succ[v]: bitmask of v's successors).

    Two-cycles are taken greedily first; every strongly connected component with a cycle
    left after removing them holds at least one more, disjoint from the rest. Any set of
    disjoint cycles bounds the extra moves, so this is a valid (if not the largest) count.
    """
    m = len(succ)
    alive = (1 << m) - 1
    count = 0
    for v in range(m):
        if not (alive >> v) & 1:
            continue
        mutual = succ[v] & alive & ~(1 << v)
        while mutual:
            low = mutual & -mutual
            u = low.bit_length() - 1
            if (succ[u] >> v) & 1:
                alive &= ~((1 << v) | low)
                count += 1
                break
            mutual ^= low
    # Vertices with no successor left, and then those with no predecessor left, are on no cycle: peel them
    # off first (in the mostly acyclic graphs of a search, usually all of them), then count the components
    # with a cycle among the rest.
    alive = _peel(alive, succ)
    if not alive:
        return count
    pred = [0] * m
    x = alive
    while x:
        low = x & -x
        y = succ[low.bit_length() - 1] & alive
        while y:
            lu = y & -y
            pred[lu.bit_length() - 1] |= low
            y ^= lu
        x ^= low
    alive = _peel(_peel(alive, pred), succ)
    done = 0
    for v in bits(alive):
        if (done >> v) & 1:
            continue
        ahead = _closure(1 << v, succ, alive)
        if (ahead >> v) & 1:  # v is on a cycle: its component is what it reaches and what reaches it
            count += 1
            done |= (ahead & _closure(1 << v, pred, alive)) | (1 << v)
    return count
