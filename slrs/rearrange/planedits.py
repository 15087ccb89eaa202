"""Plan edits: an object's moves rewritten so the plan has fewer moves and stays possible.

An object that moves k times in a plan (start -> t1 -> ... -> tk) moves twice or more only because it
was in the way or its goal was not ready. `tidy` tries, for every object and every stretch of its
moves (its i-th to its j-th, i < j), to make them fewer:

- *early*: one move to tj where its i-th move was (taskplans.shorten does this for neighbours);
- *late*: no move until its j-th, which then goes straight to tj (it stays where it stood meanwhile);
- *re-park*: for j >= i + 2, one move to another free placement p where its i-th move was and one to
  tj where its j-th was (two moves for j - i + 1), p taken among the placements free there, in order.

An edit is kept if the plan stays `possible` (every pick and place reachable where it is made, no
move learned to fail, the goal reached); the first edit found is taken and the search starts again,
until none applies or `max_checks` plans have been checked (so it is bounded by counts). The result
is never longer than the plan given.
"""

from __future__ import annotations

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.taskplans import Allowed, Move, apply, possible, shorten

MAX_CHECKS = 4000  # tidy: plans checked in all


def tidy(task: TaskModel, start: Arrangement, moves: list[Move], allowed: Allowed | None = None,
         max_checks: int = MAX_CHECKS) -> tuple[list[Move], int]:
    """The plan with fewer moves per object where that keeps it possible (see the module doc); and
    the plans checked."""
    moves = shorten(task, start, moves, allowed)
    checks = 0
    while checks < max_checks:
        found = None
        per: dict[int, list[int]] = {}
        for k, (o, _) in enumerate(moves):
            per.setdefault(o, []).append(k)
        for o, ks in per.items():
            if len(ks) < 2 or found is not None:
                continue
            for span in range(len(ks) - 1, 0, -1):  # longest stretches first: they save the most
                for i in range(len(ks) - span):
                    a, b = ks[i], ks[i + span]
                    for cand in _edits(task, start, moves, o, a, b, ks):
                        checks += 1
                        if possible(task, start, cand, allowed):
                            found = cand
                            break
                        if checks >= max_checks:
                            break
                    if found is not None or checks >= max_checks:
                        break
                if found is not None or checks >= max_checks:
                    break
        if found is None:
            break
        moves = shorten(task, start, found, allowed)
    return moves, checks


def _edits(task: TaskModel, start: Arrangement, moves: list[Move], o: int, a: int, b: int,
           ks: list[int]) -> list[list[Move]]:
    """The candidate plans for object o's moves at plan indices a..b (see the module doc), best first."""
    inner = {k for k in ks if a <= k <= b}
    target = moves[b][1]
    src = apply(start, moves[:a])[o]
    keep = [m for k, m in enumerate(moves) if k not in inner]
    before = sum(1 for k in range(a) if k not in inner)  # index in `keep` where the a-th move was
    after = sum(1 for k in range(b) if k not in inner)  # ... and where the b-th was
    out = []
    if target != src:
        out.append(keep[:before] + [(o, target)] + keep[before:])  # early
        out.append(keep[:after] + [(o, target)] + keep[after:])  # late
    else:
        out.append(keep)  # it comes back to where it stood: none of these moves is needed
    if len(inner) >= 3:  # re-park: two moves for three or more
        occ = task.occupancy(apply(start, moves[:a]))
        for p in range(task.P):
            if task.of[p] and not (occ >> p) & 1 and p != target:
                out.append(keep[:before] + [(o, p)] + keep[before:after] + [(o, target)] + keep[after:])
    return out
