"""Plan repair: the rest of a task plan mended around a move whose motions failed.

When a candidate plan's move fails its motions, the moves after it were planned for an arrangement
the plan still reaches, so most of them stay good. `repair` keeps them and mends the failed move
(the first of `moves`), trying in turn:

- *another buffer*: a failed move to a buffer goes to another free placement instead (the object's
  next move then leaves from there), the free placements taken by `score` (best first) or else in
  placement order;
- *later*: the failed move is made after some of the moves that follow it (the objects in its way
  may have left by then), as early as possible; delayed up to the object's own next move, it is
  left out (the object leaves from where it stands).

A candidate counts only if it is `possible` under the tables and the moves learned to fail
(`allowed`, which by then includes the failure). The shortest candidate (the earliest found among
equals) is returned, or None if none is possible; the caller then plans again.
"""

from __future__ import annotations

from collections.abc import Callable

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.taskplans import Allowed, Move, possible

BUFFERS_TRIED = 12  # another buffer: at most this many free placements tried


def repair(task: TaskModel, arr: Arrangement, moves: list[Move], allowed: Allowed | None = None,
           score: Callable[[Arrangement, int, int], float] | None = None,
           buffers: int = BUFFERS_TRIED) -> list[Move] | None:
    """The rest of a plan from `arr` whose first move failed, mended (see the module doc), or None."""
    if not moves:
        return None
    found: list[list[Move]] = []
    o, to = moves[0]
    rest = moves[1:]
    goal = task.goal
    if to != goal[o]:
        occ = task.occupancy(arr)
        free = [b for b in range(task.P) if task.of[b] and not (occ >> b) & 1 and b not in (to, goal[o])]
        if score is not None:
            free.sort(key=lambda b: -score(arr, o, b))
        for b in free[:buffers]:
            cand = [(o, b)] + rest
            if possible(task, arr, cand, allowed):
                found.append(cand)
                break
    for j in range(1, len(moves)):
        if rest[j - 1][0] == o:  # as late as its own next move: skip it, o leaves from where it stands
            if possible(task, arr, rest, allowed):
                found.append(rest)
            break
        cand = rest[:j] + [moves[0]] + rest[j:]
        if possible(task, arr, cand, allowed):
            found.append(cand)
            break
    return min(found, key=len) if found else None
