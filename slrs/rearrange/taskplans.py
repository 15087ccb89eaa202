"""Task plans as lists of moves under a problem's reachability model (slrs.rearrange.taskmodel).

A move is (object, target placement). Here: playing a plan (`apply`), checking it move by move
(`possible`: every pick and place reachable among the objects standing where they stand, and no move
learned to fail its motions), merging an object's move into its previous one (`shorten`), re-choosing
a plan's buffers by a score (`rebuffer`, sLRS's SPITE likelihood), and `occupancy_reachable`, which
proves some instances impossible: moves depend only on which placements are occupied, so if the goal's
occupancy is not reachable from the start's at all, no plan exists under these constraints.
"""

from __future__ import annotations

import copy
from collections import deque
from collections.abc import Callable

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
