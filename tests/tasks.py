"""Task-level checks the planners' tests share, computed independently of the planners: the optimum by
breadth-first search, and a move-by-move replay under the reachability tables."""

from __future__ import annotations

from collections import deque

from slrs.rearrange.constraints import Reachability
from slrs.rearrange.taskmodel import TaskModel


def bfs_optimum(task: TaskModel, start: tuple[int, ...]) -> int:
    """Fewest actions to the goal under the reachability constraints, by breadth-first search."""
    goal = tuple(task.goal)
    seen, queue = {start: 0}, deque([start])
    while queue:
        arr = queue.popleft()
        if arr == goal:
            return seen[arr]
        for o, to in task.moves(arr):
            nxt = tuple(to if j == o else p for j, p in enumerate(arr))
            if nxt not in seen:
                seen[nxt] = seen[arr] + 1
                queue.append(nxt)
    raise AssertionError("unsolvable")


def replay(reach: Reachability, start: tuple[int, ...], moves: list[tuple[int, int]]) -> tuple[int, ...]:
    """Play moves with the table-based checks (not the bitmask model the planners use); fail on a blocked one."""
    arr = tuple(start)
    for o, to in moves:
        assert to not in arr and reach.movable(o, arr, to), (o, arr[o], to)
        arr = tuple(to if j == o else p for j, p in enumerate(arr))
    return arr
