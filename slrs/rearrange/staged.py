"""Goal-by-goal task planning for dense shelves (the "staged" strategy's planner where the straight-to-goal
one, slrs.rearrange.direct, gives up; its stages are that planner's too).

At 12 objects among 16 placements a best-first search over whole arrangements
finds no plan in seconds: its estimates are flat over thousands of arrangements
(about 2,000 expansions a second in Python). The shelf has structure that such a
search does not use: it is reached from the front, so a goal deep in the shelf
must be filled before the placements in front of it are, and while one object is
being brought to its goal the other objects are interchangeable obstacles.

The planner fills goals one at a time, deepest first (`depths`: 0 for a
placement with a grasp nothing can block, else one more than the deepest
placement in the way of its least deep grasp; objects already at their goal are
taken first, free, then the cheapest stage by its estimate). A stage brings one object a to its goal g:

- an A* over (occupancy, where a stands): the other objects are only
  obstacles, so arrangements that differ only in who stands where are one state
  (among equal estimates, the arrangement whose moved objects are least in the way
  of the goals still to fill and the picks still to come, `_harm`; then those with
  more objects at their goal);
- filled goals are locked: nothing moves off or onto them;
- its estimate is admissible for the stage: every object in the way of a's
  least-blocked (pick, place) grasp pair must move once, and so must every object
  that locking g would shut in (no pick grasp left without a locked placement);
- it ends when a is at g and nothing is shut in; a stage that would leave an
  unfilled goal with every place grasp behind locked placements is not tried;
- first only the objects in a's way (and, recursively, in the way of picking
  those) move; if that fails, any object may.

Stages are chosen depth-first: a stage that leaves no way on is undone and the
next candidate tried. The plan is then shortened: an object's move is merged into
its previous move (s -> t, ..., t -> u becomes s -> u) while every move of the
plan stays possible (taskplans.shorten). The plan helpers (slrs.rearrange.taskplans)
and the optimum (slrs.rearrange.optimal) can also be imported from here.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.optimal import Optimum, improve, optimum, shortest_within
from slrs.rearrange.taskmodel import TaskModel, bits
from slrs.rearrange.taskplans import (
    Allowed,
    Clear,
    Forbidden,
    Move,
    apply,
    occupancy_reachable,
    possible,
    rebuffer,
    retargeted,
    shorten,
)

# (the plan helpers and the optimum, from their modules, are also importable from here)
__all__ = ["HARM_GOAL", "STAGE_LIMIT", "Allowed", "Clear", "Forbidden", "Move", "Optimum", "StagedPlanner", "apply",
           "cones", "depths", "improve", "occupancy_reachable", "optimum", "possible", "rebuffer", "retargeted",
           "shorten", "shortest_within"]

HARM_GOAL = 50  # the stage search's tie-break: what leaving an object on a goal still to fill counts
STAGE_LIMIT = 3000  # A* expansions per stage attempt


def depths(task: TaskModel) -> list[int]:
    """Per placement: 0 if some grasp there has nothing in its way, else 1 + the deepest placement in
    the way of its least deep grasp (placements without grasps: a large number)."""
    P = task.P
    d: list[int | None] = [None] * P
    for p in range(P):
        if any(not (task.pick[g] | task.place[g]) for g in task.of[p]):
            d[p] = 0
    changed = True
    while changed:
        changed = False
        for p in range(P):
            for g in task.of[p]:
                m = task.pick[g] | task.place[g]
                qs = [d[q] for q in range(P) if (m >> q) & 1]
                if qs and all(x is not None for x in qs):
                    v = 1 + max(x for x in qs if x is not None)
                    if d[p] is None or v < d[p]:  # type: ignore[operator]
                        d[p], changed = v, True
    return [99 if x is None else x for x in d]



def cones(task: TaskModel) -> list[int]:
    """Per placement q, the placements in front of it (a bitmask): those in the way of any of its grasps,
    and, recursively, of theirs. A motion to or from q passes near them."""
    direct = [0] * task.P
    for q in range(task.P):
        for g in task.of[q]:
            direct[q] |= task.pick[g] | task.place[g]
    out = []
    for q in range(task.P):
        seen, frontier = 0, direct[q]
        while frontier:
            seen |= frontier
            nxt = 0
            for q in bits(frontier):
                nxt |= direct[q]
            frontier = nxt & ~seen
        out.append(seen & ~(1 << q))
    return out


class StagedPlanner:
    """Plans under one problem's reachability model, goal by goal (see the module doc)."""

    def __init__(self, task: TaskModel, allowed: Allowed | None = None, check: Callable[[], None] | None = None,
                 stage_limit: int = STAGE_LIMIT, clear: Clear | None = None,
                 forbidden: Forbidden | None = None) -> None:
        self.task, self.allowed, self.check, self.stage_limit = task, allowed, check, stage_limit
        self.clear = clear
        self.forbidden = forbidden  # the stage search's faster form of `allowed`, where given
        self.goal = tuple(task.goal)
        self.n = len(self.goal)
        self.depth = depths(task)
        self.cone = cones(task)  # per placement, those in front of it
        self.expansions = 0  # A* expansions over all stages, for the statistics
        self.stages = 0  # stage attempts
        self._dead: dict[int, int] = {}

    # -- one stage -----------------------------------------------------------------------

    def _shut_in(self, locked: int) -> int:
        """Placements (not locked; a bitmask) from which nothing can be picked while `locked` is occupied."""
        r = self._dead.get(locked)
        if r is None:
            t = self.task
            r = self._dead[locked] = sum(1 << q for q in range(t.P) if t.of[q] and not (locked >> q) & 1
                                         and not any(not t.pick[g] & locked for g in t.of[q]))
        return r

    def _h(self, occ: int, pa: int, g: int, locked: int, a: int | None = None) -> int | None:
        """Admissible estimate of the stage's moves left (None: a's goal is out of reach for good).
        With `clear` (and object a given), the placements a must wait to be emptied count as in the way."""
        t = self.task
        shut = (occ & self._shut_in(locked | (1 << g))).bit_count()
        if pa == g:
            return shut
        occ_a = occ & ~(1 << pa)
        first = 0 if self.clear is None or a is None else self.clear(a, pa, -1)
        if first & locked:
            return None  # a has to wait for a placement that stays filled
        best = None
        for gp in t.of[pa]:
            mp = t.pick[gp]
            if mp & locked:
                continue
            for gq in t.of[g]:
                mq = t.place[gq]
                if mq & locked:
                    continue
                c = ((mp | mq | first | (1 << g)) & occ_a).bit_count()
                if best is None or c < best:
                    best = c
        return None if best is None else best + 1 + shut

    def _zone(self, arr: Arrangement, a: int, locked: int) -> int:
        """Placements whose objects may have to move for a's stage: in the way of a's usable grasps
        where it stands and at its goal, and, recursively, in the way of picking those."""
        t, g = self.task, self.goal[a]
        z = 1 << g
        if self.clear is not None:  # placements a must wait to be emptied (learned from failed motions)
            z |= self.clear(a, arr[a], g) & ~locked
        for p, masks in ((arr[a], t.pick), (g, t.place)):
            for gr in t.of[p]:
                if not masks[gr] & locked:
                    z |= masks[gr]
        frontier = z
        while frontier:
            nxt = 0
            for q in range(t.P):
                if (frontier >> q) & 1:
                    for gr in t.of[q]:
                        if not t.pick[gr] & locked:
                            nxt |= t.pick[gr]
            frontier = nxt & ~z
            z |= nxt
        return z

    def stage(self, arr: Arrangement, a: int, locked: int) -> list[Move] | None:
        """Moves that bring object a to its goal without touching `locked`, or None."""
        t, g = self.task, self.goal[a]
        after = locked | (1 << g)
        for j in range(self.n):  # locking g must leave every other unfilled goal a place grasp
            u = self.goal[j]
            if j != a and not (locked >> u) & 1 and not any(not t.place[x] & after for x in t.of[u]):
                return None
        self.stages += 1
        found = self._astar(arr, a, locked, self._zone(arr, a, locked))
        return found if found is not None else self._astar(arr, a, locked, None)

    def _astar(self, arr: Arrangement, a: int, locked: int, zone: int | None) -> list[Move] | None:
        t, goal, g = self.task, self.goal, self.goal[a]
        occ0 = t.occupancy(arr)
        h0 = self._h(occ0, arr[a], g, locked, a)
        if h0 is None:
            return None
        best = {(occ0, arr[a]): 0}
        parents: dict[Arrangement, tuple[Arrangement, int, int] | None] = {}
        at0 = sum(arr[j] == goal[j] for j in range(self.n))
        forbidden = self.forbidden
        allowed = self.allowed if forbidden is None else None  # (forbidden answers for every target at once)
        harm = self._harm(arr, a, locked | (1 << g))
        hs0 = sum(harm[p] for p in arr)
        heap: list[tuple] = [(h0, hs0, h0, -at0, 0, tuple(arr), occ0, None)]
        exp = 0
        while heap and exp < self.stage_limit:
            _, hs, h, neg_at, d, cur, occ, came = heapq.heappop(heap)
            if cur in parents:
                continue
            parents[cur] = came
            if cur[a] == g and h == 0:
                moves = []
                node = came
                while node is not None:
                    prev, o, to = node
                    moves.append((o, to))
                    node = parents[prev]
                self.expansions += exp
                return moves[::-1]
            exp += 1
            if self.check is not None and exp % 256 == 0:
                self.check()
            free, freed_by = self._placeable(occ)
            for o in range(self.n):
                s = cur[o]
                if (locked >> s) & 1 or (zone is not None and o != a and not (zone >> s) & 1):
                    continue
                others = occ & ~(1 << s)
                if not t.can_pick(s, others):
                    continue
                # targets t.can_place allows with o lifted, in increasing order (the order decides ties in `best`)
                targets = (free | freed_by.get(s, 0)) & ~(locked | others | (1 << s) | (0 if o == a else 1 << g))
                at_o = neg_at + (s == goal[o])
                if forbidden is not None and targets:
                    targets &= ~forbidden(o, s, others, targets)
                while targets:
                    low = targets & -targets
                    targets ^= low
                    to = low.bit_length() - 1
                    if allowed is not None and not allowed(o, s, to, others):
                        continue
                    nocc = others | low
                    pa = to if o == a else cur[a]
                    key = (nocc, pa)
                    if best.get(key, 1 << 30) <= d + 1:
                        continue
                    hh = self._h(nocc, pa, g, locked, a)
                    if hh is None:
                        continue
                    best[key] = d + 1
                    nxt = cur[:o] + (to,) + cur[o + 1:]
                    heapq.heappush(heap, (d + 1 + hh, hs - harm[s] + harm[to], hh, at_o - (to == goal[o]), d + 1, nxt,
                                          nocc, (cur, o, to)))
        self.expansions += exp
        return None

    def _harm(self, arr: Arrangement, a: int, locked: int) -> list[int]:
        """Per placement, how much an object left there is in the way of the moves still to come after
        a's stage (a's goal and `locked` filled): per goal still to fill, the share of its usable place
        grasps the placement blocks, and per object not at its goal (other than a) the same for its pick
        grasps where it stands (in hundredths); HARM_GOAL more if it is a goal still to fill, and the
        share of its own pick grasps crossing such goals. The stage search's tie-break among equally
        short stages: buffers out of the way of the rest of the plan."""
        t, goal = self.task, self.goal
        out = [0] * t.P
        open_goals = 0
        needs: list[tuple[int, list[int]]] = []
        for j in range(self.n):
            q = goal[j]
            if (locked >> q) & 1 or j == a:
                continue
            open_goals |= 1 << q
            needs.append((q, t.place))
            if arr[j] != q:
                needs.append((arr[j], t.pick))
        for q, masks in needs:
            usable = [m for m in (masks[x] for x in t.of[q]) if not m & locked]
            if not usable:
                continue
            k = len(usable)
            for p in range(t.P):
                c = sum((m >> p) & 1 for m in usable)
                if c:
                    out[p] += (100 * c) // k
        for p in range(t.P):
            if (open_goals >> p) & 1:
                out[p] += HARM_GOAL
            usable = [m for m in (t.pick[x] for x in t.of[p]) if not m & locked]
            if usable:
                out[p] += (100 * sum(1 for m in usable if m & open_goals)) // len(usable)
        return out

    def _placeable(self, occ: int) -> tuple[int, dict[int, int]]:
        """Where an object can be put down among `occ` less the lifted one: the placements with a place grasp
        no placement of `occ` blocks (for any lifted object), and per placement s, those whose only blocker
        of some place grasp is s (free once the object on s is lifted). The stage search's successor filter,
        computed once per expansion instead of per object and target."""
        t = self.task
        free, freed_by = 0, dict[int, int]()
        for q in range(t.P):
            sole = 0
            for gr in t.of[q]:
                m = t.place[gr] & occ
                if not m:
                    free |= 1 << q
                    break
                if not m & (m - 1):
                    sole |= m
            else:
                while sole:
                    b = sole & -sole
                    sole ^= b
                    k = b.bit_length() - 1
                    freed_by[k] = freed_by.get(k, 0) | (1 << q)
        return free, freed_by

    # -- the plan ------------------------------------------------------------------------

    def _candidates(self, arr: Arrangement, done: frozenset[int]) -> list[int]:
        """Objects for the next stage: deepest goals first; among equals those already at their goal,
        then the cheapest stage by its estimate (measured: 9-8% shorter plans than object order)."""
        goal, occ = self.goal, self.task.occupancy(arr)
        locked = 0
        for j in done:
            locked |= 1 << goal[j]

        def cost(j: int) -> int:
            h = self._h(occ, arr[j], goal[j], locked, j)
            return 1 << 20 if h is None else h

        return sorted((j for j in range(self.n) if j not in done),
                      key=lambda j: (-self.depth[goal[j]], arr[j] != goal[j], cost(j), j))

    def plan(self, arr: Arrangement, max_stages: int = 400, max_expansions: int | None = None) -> list[Move] | None:
        """A plan from arr to the goal (shortened), or None if the stages found none (within `max_stages`
        stage attempts and, if given, about `max_expansions` A* expansions: checked between stages)."""
        start = tuple(arr)
        spent = self.expansions
        # (arrangement, locked, done, moves so far, candidates left); depth-first over stage choices
        stack: list[tuple[Arrangement, int, frozenset[int], list[Move], list[int] | None]] = [
            (start, 0, frozenset(), [], None)]
        tried = 0
        while stack:
            cur, locked, done, moves, cands = stack.pop()
            if len(done) == self.n:
                return shorten(self.task, start, moves, self.allowed)
            if cands is None:
                cands = self._candidates(cur, done)
            while cands:
                a, cands = cands[0], cands[1:]
                tried += 1
                if tried > max_stages or (max_expansions is not None and self.expansions - spent > max_expansions):
                    return None
                ms = self.stage(cur, a, locked)
                if ms is None:
                    continue
                stack.append((cur, locked, done, moves, cands))
                stack.append((apply(cur, ms), locked | (1 << self.goal[a]), done | {a}, moves + ms, None))
                break
        return None
