"""Shortest task plans: the optimum under the reachability tables, and shortcuts of a plan's stretches.

`optimum` is an A* over arrangements under the admissible bound (TaskModel.lower_bound), deeper
arrangements first among equal estimates: the shortest plan, or the bound it proved when it stops.
`improve` replaces stretches of a plan by shorter ways between the same two arrangements
(`shortest_within`, the same A* retargeted to the stretch's end), within counted expansions.
"""

from __future__ import annotations

import heapq
from collections.abc import Callable
from dataclasses import dataclass

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.taskplans import Allowed, Move, apply, retargeted, shorten

# improve: stretches of at most WINDOW moves, WINDOW_LIMIT A* expansions each, IMPROVE_BUDGET in all, and at most
# IMPROVE_WORK successors generated in all (an expansion at 16 objects on shelf_wide generates ~350 successors, ~60
# at 9 on shelf_3x6: the expansion budget alone let one pass take a minute there; at 9 objects a pass generates at
# most ~110,000)
WINDOW, WINDOW_LIMIT, IMPROVE_BUDGET, IMPROVE_WORK = 12, 400, 20000, 400_000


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
            check: Callable[[], None] | None = None, max_work: int = IMPROVE_WORK) -> tuple[list[Move], int]:
    """Shortcut the plan: replace stretches of at most `window` moves (longest first) by a shorter
    way between the same two arrangements, found by `shortest_within` (at most `limit` expansions
    each, `budget` expansions and `max_work` successors in all, so the result is deterministic); then
    `shorten`. Returns the plan (still possible, never longer) and the expansions spent."""
    moves = shorten(task, start, moves, allowed)
    spent = work = 0
    changed = True
    while changed and spent < budget and work < max_work:
        changed = False
        arrs = [start]
        for m in moves:
            arrs.append(apply(arrs[-1], [m]))
        for w in range(min(window, len(moves)), 1, -1):
            for i in range(len(moves) - w + 1):
                if spent >= budget or work >= max_work:
                    break
                if check is not None:
                    check()
                sub, _, exp, did = _astar(task, arrs[i], arrs[i + w], w, min(limit, budget - spent), allowed,
                                          deeper_first=False, max_work=max_work - work)
                spent, work = spent + exp, work + did
                if sub is not None:
                    moves = moves[:i] + sub + moves[i + w:]
                    changed = True
                    break
            if changed:
                break
    return shorten(task, start, moves, allowed), spent
