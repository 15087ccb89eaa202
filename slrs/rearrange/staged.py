"""Goal-by-goal task planning for dense shelves (the planner of the "staged" strategy, rearrange.strategies.staged).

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
  (among equal estimates, arrangements with more objects at their goal first);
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
plan stays possible. `rebuffer` lets a caller (sLRS) choose, for every move to a
buffer, the buffer its SPITE likelihood prefers among those keeping the plan
possible.

`occupancy_reachable` proves some instances impossible: moves depend only on
which placements are occupied, so if the goal's occupancy is not reachable from
the start's at all, no plan exists under these constraints.
"""

from __future__ import annotations

import copy
import heapq
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.taskmodel import TaskModel

Move = tuple[int, int]  # (object, target placement)
# allowed(object, from, to, occupancy of the others): False for moves known to fail their motions
Allowed = Callable[[int, int, int, int], bool]
# clear(object, from, to): placements that must be empty before the object may leave `from` for `to`
# (to -1: for any target); learned from the blockers of failed motions (slrs.rearrange.blockers)
Clear = Callable[[int, int, int], int]
# forbidden(object, from, occupancy of the others, targets): the targets (bitmask) `allowed` would refuse
Forbidden = Callable[[int, int, int, int], int]
STAGE_LIMIT = 3000  # A* expansions per stage attempt
# improve: stretches of at most WINDOW moves, WINDOW_LIMIT A* expansions each, IMPROVE_BUDGET in all
WINDOW, WINDOW_LIMIT, IMPROVE_BUDGET = 12, 400, 20000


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


def apply(arr: Arrangement, moves: list[Move]) -> Arrangement:
    """The arrangement after the moves."""
    out = list(arr)
    for o, to in moves:
        out[o] = to
    return tuple(out)


def possible(task: TaskModel, start: Arrangement, moves: list[Move], allowed: Allowed | None = None) -> bool:
    """Every move is possible where it is made (reachability, learned failures) and the plan ends at the goal."""
    arr = list(start)
    occ = task.occupancy(start)
    for o, to in moves:
        others = occ & ~(1 << arr[o])
        if not (task.can_pick(arr[o], others) and task.can_place(to, others)):
            return False
        if allowed is not None and not allowed(o, arr[o], to, others):
            return False
        arr[o], occ = to, others | (1 << to)
    return tuple(arr) == tuple(task.goal)


def shorten(task: TaskModel, start: Arrangement, moves: list[Move], allowed: Allowed | None = None) -> list[Move]:
    """Merge an object's move into its previous move while the plan stays possible (see the module doc)."""
    moves = list(moves)
    changed = True
    while changed:
        changed = False
        for k in range(len(moves) - 1, 0, -1):
            o, u = moves[k]
            i = next((i for i in range(k - 1, -1, -1) if moves[i][0] == o), None)
            if i is None:
                continue
            src = apply(start, moves[:i])[o]
            cand = moves[:i] + ([] if u == src else [(o, u)]) + moves[i + 1:k] + moves[k + 1:]
            if possible(task, start, cand, allowed):
                moves, changed = cand, True
                break
    return moves


def retargeted(task: TaskModel, goal: Arrangement) -> TaskModel:
    """The same reachability model with another goal (its lower bound then bounds the moves to `goal`)."""
    t = copy.copy(task)
    t.goal = tuple(goal)
    return t


def shortest_within(task: TaskModel, a: Arrangement, b: Arrangement, fewer_than: int, limit: int,
                    allowed: Allowed | None = None) -> tuple[list[Move] | None, int]:
    """A plan from a to b with fewer than `fewer_than` moves (the shortest such), or None; and the
    expansions spent. A* with the admissible bound towards b; it gives up after `limit` expansions."""
    moves, _, exp, _ = _astar(task, a, b, fewer_than, limit, allowed, deeper_first=False)
    return moves, exp


@dataclass(frozen=True)
class Optimum:
    """What an optimal task search established: a shortest plan (if it finished) and a proven bound.

    `bound` is a length no plan under the reachability tables can beat: the optimum's length when
    `moves` is set, else the least estimate left on A*'s frontier when it stopped (at least the
    instance's lower bound). `impossible`: the search ran out of arrangements, so no plan exists.
    `work`: the successor arrangements it generated (its time is about proportional to them)."""

    moves: list[Move] | None
    bound: int
    expansions: int
    impossible: bool = False
    work: int = 0

    @property
    def proven(self) -> bool:
        return self.moves is not None


def optimum(task: TaskModel, start: Arrangement, limit: int, allowed: Allowed | None = None,
            check: Callable[[], None] | None = None, max_work: int | None = None) -> Optimum:
    """The shortest plan from `start` to the task's goal under the reachability tables (A* with the
    admissible bound, deeper nodes first among equal estimates), or, after `limit` expansions (or
    `max_work` generated successors), the bound it proved. Deterministic; no motions. What any
    planner's plan length is measured against."""
    if start == task.goal:
        return Optimum([], 0, 0)
    none = 1 << 30
    moves, bound, exp, work = _astar(task, start, task.goal, none, limit, allowed, deeper_first=True, check=check,
                                     max_work=max_work)
    if moves is None and bound >= none:
        return Optimum(None, task.lower_bound(start), exp, impossible=True, work=work)
    return Optimum(moves, len(moves) if moves is not None else bound, exp, work=work)


def _astar(task: TaskModel, a: Arrangement, b: Arrangement, fewer_than: int, limit: int,
           allowed: Allowed | None, deeper_first: bool, check: Callable[[], None] | None = None,
           max_work: int | None = None) -> tuple[list[Move] | None, int, int, int]:
    """A* from a to b over plans shorter than `fewer_than`: (the shortest plan or None, a proven lower
    bound on its length, expansions, successors generated). Without a plan the bound is the least f
    left when it stopped (`fewer_than` once nothing is left)."""
    t = retargeted(task, b)
    h0 = t.lower_bound(a)
    if h0 >= fewer_than:
        return None, fewer_than, 0, 0
    work_cap = max_work if max_work is not None else 1 << 62
    tie = -1 if deeper_first else 1
    heap: list[tuple[int, int, Arrangement]] = [(h0, 0, a)]
    best = {a: 0}
    parents: dict[Arrangement, tuple[Arrangement, int, int] | None] = {a: None}
    exp = work = 0
    while heap:
        f, dt, cur = heapq.heappop(heap)
        d = dt * tie
        if f >= fewer_than or exp >= limit or work >= work_cap:
            return None, min(f, fewer_than), exp, work
        if best[cur] < d:
            continue
        if cur == b:
            moves: list[Move] = []
            node = parents[cur]
            while node is not None:
                prev, o, to = node
                moves.append((o, to))
                node = parents[prev]
            return moves[::-1], d, exp, work
        exp += 1
        if check is not None and exp % 256 == 0:
            check()
        occ_all = task.occupancy(cur)
        for o, to in task.moves(cur):
            work += 1
            nxt = tuple(to if j == o else p for j, p in enumerate(cur))
            # objects off b need a move each: a cheap bound before the full one
            if d + 1 + sum(x != y for x, y in zip(nxt, b)) >= fewer_than or best.get(nxt, 1 << 30) <= d + 1:
                continue
            if allowed is not None and not allowed(o, cur[o], to, occ_all & ~(1 << cur[o])):
                continue
            h = t.lower_bound(nxt)
            if d + 1 + h >= fewer_than:
                continue
            best[nxt], parents[nxt] = d + 1, (cur, o, to)
            heapq.heappush(heap, (d + 1 + h, (d + 1) * tie, nxt))
    return None, fewer_than, exp, work


def improve(task: TaskModel, start: Arrangement, moves: list[Move], allowed: Allowed | None = None,
            window: int = WINDOW, limit: int = WINDOW_LIMIT, budget: int = IMPROVE_BUDGET,
            check: Callable[[], None] | None = None) -> tuple[list[Move], int]:
    """Shortcut the plan: replace stretches of at most `window` moves (longest first) by a shorter
    way between the same two arrangements, found by `shortest_within` (at most `limit` expansions
    each, `budget` in all, so the result is deterministic); then `shorten`. Returns the plan (still
    possible, never longer) and the expansions spent."""
    moves = shorten(task, start, moves, allowed)
    spent = 0
    changed = True
    while changed and spent < budget:
        changed = False
        arrs = [start]
        for m in moves:
            arrs.append(apply(arrs[-1], [m]))
        for w in range(min(window, len(moves)), 1, -1):
            for i in range(len(moves) - w + 1):
                if spent >= budget:
                    break
                if check is not None:
                    check()
                sub, exp = shortest_within(task, arrs[i], arrs[i + w], w, min(limit, budget - spent), allowed)
                spent += exp
                if sub is not None:
                    moves = moves[:i] + sub + moves[i + w:]
                    changed = True
                    break
            if changed:
                break
    return shorten(task, start, moves, allowed), spent


def rebuffer(task: TaskModel, start: Arrangement, moves: list[Move], score: Callable[[Arrangement, int, int], float],
             allowed: Allowed | None = None, tries: int = 6) -> list[Move]:
    """For every move to a buffer (not the object's goal), the free placement with the best
    score(arrangement, object, buffer) x score of the object's next move out of it, among the
    `tries` best that keep the plan possible; the planner's own choice if none scores better."""
    moves = list(moves)
    goal = task.goal
    for k, (o, to) in enumerate(moves):
        if to == goal[o]:
            continue
        before = apply(start, moves[:k])
        nxt = next((i for i in range(k + 1, len(moves)) if moves[i][0] == o), None)

        def value(b: int, plan: list[Move] = moves, before: Arrangement = before, o: int = o, k: int = k,
                  nxt: int | None = nxt) -> float:
            s = score(before, o, b)
            if nxt is not None:
                trial = plan[:k] + [(o, b)] + plan[k + 1:]
                s *= score(apply(start, trial[:nxt]), o, trial[nxt][1])
            return s

        occ = task.occupancy(before)
        free = [b for b in range(task.P) if task.of[b] and not (occ >> b) & 1 and b != goal[o]]
        scored = sorted(((value(b), -b) for b in free), reverse=True)[:tries]
        mine = value(to)
        for s, nb in scored:
            b = -nb
            if s <= mine:
                break
            trial = moves[:k] + [(o, b)] + moves[k + 1:]
            if possible(task, start, trial, allowed):
                moves = trial
                break
    return moves


def occupancy_reachable(task: TaskModel, start: Arrangement, goal: Arrangement, limit: int = 5000) -> bool | None:
    """Can the goal's set of occupied placements be reached from the start's at all? False proves
    the instance impossible under these constraints; None if more than `limit` occupancies were seen."""
    s, g = task.occupancy(start), task.occupancy(goal)
    seen, queue = {s}, deque([s])
    while queue:
        if s == g or g in seen:
            return True
        if len(seen) > limit:
            return None
        occ = queue.popleft()
        for p in range(task.P):
            if not (occ >> p) & 1:
                continue
            others = occ & ~(1 << p)
            if not task.can_pick(p, others):
                continue
            for t in range(task.P):
                if t != p and task.can_place(t, others):
                    n = others | (1 << t)
                    if n not in seen:
                        seen.add(n)
                        queue.append(n)
    return g in seen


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
        heap: list[tuple] = [(h0, h0, -at0, 0, tuple(arr), occ0, None)]
        exp = 0
        while heap and exp < self.stage_limit:
            _, h, neg_at, d, cur, occ, came = heapq.heappop(heap)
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
                    heapq.heappush(heap, (d + 1 + hh, hh, at_o - (to == goal[o]), d + 1, nxt, nocc, (cur, o, to)))
        self.expansions += exp
        return None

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
