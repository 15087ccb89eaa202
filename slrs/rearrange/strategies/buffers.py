"""The "buffers" strategy: no perturbations, a best-first search in which a buffer move is an action.

Moving any reachable object to any free placement is an action like moving one to its goal, ordered
by actions so far + HEURISTIC_WEIGHT x an admissible lower bound on the actions still needed
(taskmodel.TaskModel.lower_bound: objects not at goal, cycles of the who-must-move-first graph,
objects at their goal that block a pending grasp). sLRS weighs an action when it is first taken out
of the queue (lazily: only actions the search gets to; with SPITE's labels of a cached object-free
transfer path, weighting.FixedPathEstimator, since this search weighs far more actions than LRS's
tree) and puts it back with its weight as a penalty if that makes it no longer the best. Candidate
plans are validated lazily; a move whose motions fail is learned (slrs.rearrange.learning), while the
arrangements of the pruned subtree stay reachable by other moves. A validated plan is shortened
(slrs.rearrange.shortening).
"""

from __future__ import annotations

import heapq
from collections.abc import Generator, Iterator
from typing import TYPE_CHECKING

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.events import NO_PLAN, Event, Expanded, Failed, FailureKind, NodeStatus, Solved, Weighted
from slrs.rearrange.search import PRUNED, SearchCore, SearchNode, SearchStrategy
from slrs.rearrange.shortening import shorten_validated
from slrs.rearrange.validation import validate

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

HEURISTIC_WEIGHT = 2.0  # f = actions so far + this x the lower bound on the actions left
# with sLRS: f += penalty x (min(weight, cap) - 1); 0: weights only break ties
WEIGHT_PENALTY, WEIGHT_CAP = 0.0, 10.0


class BufferSearch(SearchStrategy):
    """Best-first over arrangements, buffer moves included, from two queues taken in turn.

    Children are queued as moves and become tree nodes only when the search takes them out of a
    queue (most never are), so the tree shows the moves the search actually tried. One queue is
    ordered by the admissible bound, the other by the blocking estimate. A move is queued with its
    parent's estimate and evaluated when first taken out.
    """

    learns_failures = True

    def __init__(self, core: SearchCore, spite: Spite | None) -> None:
        super().__init__(core, spite)
        self.heap2: list[tuple] = []  # the second queue (by the blocking estimate); the first is the core's
        self.h_memo: tuple[dict[Arrangement, float], dict[Arrangement, float]] = ({}, {})
        # shallowest depth each arrangement was queued at, and from which parent
        self.queued_depth: dict[Arrangement, tuple[int, int]] = {}
        self.seq = 0

    def key(self, n: SearchNode, queue: int = 0) -> tuple:
        penalty = WEIGHT_PENALTY * (min(n.weight, WEIGHT_CAP) - 1.0)
        h = n.h if queue == 0 else self.estimate(1, n.arr)
        return (n.depth + HEURISTIC_WEIGHT * h + penalty, -n.depth, n.weight + 0.0, n.id)

    def push(self, n: SearchNode, queue: int) -> None:
        if queue == 0:
            self.core.push(n)
            return
        n.queued = True
        self.core.alive[n.arr] = n.id
        heapq.heappush(self.heap2, self.key(n, queue))

    def estimate(self, queue: int, arr: Arrangement) -> float:
        """The queue's estimate of the actions left from arr: 0 the admissible bound, 1 the blocking estimate."""
        memo = self.h_memo[queue]
        h = memo.get(arr)
        if h is None:
            task = self.core.task
            h = memo[arr] = float(task.lower_bound(arr) if queue == 0 else task.blocking_estimate(arr))
        return h

    def search(self, root: SearchNode) -> Generator[Event, None, Solved | Failed]:
        core = self.core
        root.h = core.stats.lower_bound
        self.push(root, 0)
        goal = tuple(core.problem.goal)
        turn = 0
        while True:
            core.check_time()
            if not core.heap and not self.heap2:
                return core.failed(f"{NO_PLAN} (every arrangement reachable under the constraints was searched)",
                                   FailureKind.EXHAUSTED)
            qi = turn % 2 if core.heap and self.heap2 else (0 if core.heap else 1)
            turn += 1
            heap = self.heap2 if qi else core.heap
            entry = heapq.heappop(heap)
            if len(entry) == 4:  # a tree node
                n = core.nodes[entry[-1]]
                if not n.queued or n.status in PRUNED:
                    continue
            else:  # a queued move: (f, -depth, weight, seq, parent, object, target, arrangement, evaluated)
                *_, pid, o, to, arr, evaluated = entry
                p = core.nodes[pid]
                if p.status in PRUNED:
                    continue
                if core.memory.known_to_fail(o, p.arr[o], to, core.task.occupancy(p.arr) & ~(1 << p.arr[o])):
                    continue  # failed meanwhile (the same move queued in the other queue, or among fewer objects)
                if arr in core.alive:
                    if core.nodes[core.alive[arr]].parent != pid:  # (not the same move from the other queue)
                        core.skipped.setdefault(arr, []).append((pid, o, to))
                    continue
                if not evaluated:
                    key = (entry[1] * -1 + HEURISTIC_WEIGHT * self.estimate(qi, arr), entry[1], 1.0)
                    if heap and key > tuple(heap[0][:3]):
                        heapq.heappush(heap, (*key, *entry[3:-1], True))
                        continue
                n = core.new(p, arr, o, NodeStatus.OPEN)
                n.h = self.estimate(0, arr)
                if core.spite is not None:
                    event, key = core.weigh_lazily(n, qi)
                    yield event
                    if heap and key > tuple(heap[0][:3]):
                        self.push(n, qi)  # no longer the best: back in the queue with its weight
                        continue
                core.alive[arr] = n.id
                if core.spite is None:
                    yield Weighted(n.snapshot(), 1.0, None, None, core.t())
            n.queued = False
            if n.arr == goal:
                if (yield from validate(core, n, candidate=True)):
                    return (yield from shorten_validated(core, n))
                continue
            yield from self.expand(n)

    def expand(self, n: SearchNode) -> Iterator[Event]:
        """Queue a move for every object: to its goal and to every free placement reachability allows.
        A blocked move to a goal counts as a reachability prune (no tree node: there are many)."""
        core = self.core
        if n.status == NodeStatus.OPEN:
            n.status = NodeStatus.EXPANDED
        core.stats.expansions += 1
        yield Expanded(n.snapshot(), core.t())
        goal, task = core.problem.goal, core.task
        occ_all = task.occupancy(n.arr)
        depth = n.depth + 1
        for o in range(core.problem.n):
            occ = occ_all & ~(1 << n.arr[o])
            pickable = task.can_pick(n.arr[o], occ)
            for to in range(task.P):
                if to == n.arr[o] or ((occ >> to) & 1 and to != goal[o]):
                    continue
                if not (pickable and task.can_place(to, occ)):
                    core.stats.reachability_prunes += to == goal[o]
                    continue
                if core.memory.known_to_fail(o, n.arr[o], to, occ):
                    core.stats.learned_prunes += 1
                    continue
                arr = tuple(to if j == o else p for j, p in enumerate(n.arr))
                seen = self.queued_depth.get(arr)
                if seen is not None and seen[0] <= depth and core.nodes[seen[1]].status not in PRUNED:
                    continue
                self.queued_depth[arr] = (depth, n.id)
                self.queue_move(n, o, to, arr, depth)

    def queue_move(self, n: SearchNode, o: int, to: int, arr: Arrangement, depth: int) -> None:
        """Queue the move in both queues, with the parent's estimates (one action less if it reaches
        the goal, one more if it leaves it); each is evaluated when a queue first takes the move out."""
        goal = self.core.problem.goal
        step = (to == goal[o]) - (n.arr[o] == goal[o])
        self.seq += 1
        for qi, heap in enumerate((self.core.heap, self.heap2)):
            h = self.h_memo[qi].get(arr)
            known = h is not None
            est = h if h is not None else max(0.0, self.estimate(qi, n.arr) - step)
            heapq.heappush(heap, (depth + HEURISTIC_WEIGHT * est, -depth, 1.0, self.seq, n.id, o, to, arr, known))

    def revive(self, parent: SearchNode, o: int, arr: Arrangement) -> Iterator[Event]:
        """A move skipped as a duplicate of a now motion-pruned node gets queued again."""
        self.queued_depth.pop(arr, None)
        self.queue_move(parent, o, arr[o], arr, parent.depth + 1)
        return iter(())

    def pruned(self, ids: list[int]) -> None:
        for i in ids:
            self.queued_depth.pop(self.core.nodes[i].arr, None)
