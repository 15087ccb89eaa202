"""The "random" strategy: LRS's depth-first tree search with perturbations (Markowicz et al., II.B-II.D).

- the tree is rooted at the start arrangement; an action moves one object to
  its goal; reachability-pruned actions are recorded and never expanded;
- open nodes are expanded deepest first and, among equally deep nodes, lowest
  weight first (LRS weighs every action 1, so it explores in object order, as
  the original; sLRS by SPITE, see slrs.rearrange.search);
- reaching the goal arrangement gives a candidate plan, validated action by
  action from the nearest already-validated ancestor; a failed action prunes its
  subtree (a motion prune) and the search resumes;
- sLRS prunes a move when it generates it if SPITE already knows it has no motion
  (weighting.known_to_fail): a SPITE prune, counted apart from motion prunes
  (a perturbation skips such a buffer move the same way);
- when no open node is left, a perturbation: a random node of the tree (its
  branch validated first), a random object not at its goal, moved to a random
  free buffer placement (motion-validated, at most two buffers), and the search
  continues below it; at most `max_perturbations`. Subclasses choose the object
  and buffers otherwise (`moves`).
"""

from __future__ import annotations

import heapq
from collections.abc import Generator, Iterator

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.events import (
    NO_PLAN,
    ActionFailed,
    Event,
    Expanded,
    Failed,
    FailureKind,
    NodeStatus,
    Perturbation,
    PerturbationFailure,
    ReachabilityPruned,
    Solved,
    Weighted,
)
from slrs.rearrange.motion import MotionFailure
from slrs.rearrange.search import PRUNED, SearchCore, SearchNode, SearchStrategy
from slrs.rearrange.validation import validate
from slrs.spite.labels import Spite

KNOWN_TO_FAIL = ("SPITE already knows it has no motion: every roadmap way is cut by edges found colliding "
                 "with these objects standing where they are now (pruned without motion validation)")


class RandomPerturbations(SearchStrategy):
    """LRS's search: children move one object to its goal; perturbations when nothing is left open."""

    def __init__(self, core: SearchCore, spite: Spite | None) -> None:
        super().__init__(core, spite)
        # arrangement -> objects a perturbation from it found no motion to a buffer for
        self.failed_from: dict[Arrangement, set[int]] = {}

    def search(self, root: SearchNode) -> Generator[Event, None, Solved | Failed]:
        core = self.core
        core.push(root)
        goal = tuple(core.problem.goal)
        while True:
            core.check_time()
            if not core.heap:
                if core.stats.perturbations >= core.max_perturbations:
                    return core.failed(f"{NO_PLAN} (the search is exhausted after the limit of "
                                       f"{core.max_perturbations} perturbations)", FailureKind.EXHAUSTED)
                yield from self.perturb()
                continue
            _, _, nid = heapq.heappop(core.heap)
            n = core.nodes[nid]
            if not n.queued or n.status in PRUNED:
                continue
            n.queued = False
            if n.arr == goal:
                if (yield from validate(core, n, candidate=True)):
                    return core.solved(n)
                continue
            yield from self.expand(n)

    def revive(self, parent: SearchNode, o: int, arr: Arrangement) -> Iterator[Event]:
        return self.child(parent, o)

    def expand(self, n: SearchNode) -> Iterator[Event]:
        """One child per object not at its goal, moving it there."""
        core = self.core
        if n.status == NodeStatus.OPEN:
            n.status = NodeStatus.EXPANDED
        core.stats.expansions += 1
        yield Expanded(n.snapshot(), core.t())
        for o in range(core.problem.n):
            if n.arr[o] != core.problem.goal[o]:
                yield from self.child(n, o)

    def child(self, n: SearchNode, o: int) -> Iterator[Event]:
        """The child of n moving o to its goal: reachability-pruned, SPITE-pruned, or weighed and queued
        (skipped if its arrangement is already in the tree)."""
        core, goal = self.core, self.core.problem.goal
        arr = tuple(goal[o] if j == o else p for j, p in enumerate(n.arr))
        if arr in core.alive:
            core.skipped.setdefault(arr, []).append((n.id, o, goal[o]))
            return
        c = core.new(n, arr, o, NodeStatus.OPEN)
        v = core.reach.violates(o, n.arr)
        if v is not None:
            c.status = NodeStatus.REACH_PRUNED
            core.stats.reachability_prunes += 1
            names = [p.name for p in core.ws.scene.placements]
            yield ReachabilityPruned(c.snapshot(), v.describe(core.problem.names, names), core.t())
            return
        core.check_time()
        weight, likelihood, path, prefer = core.weigh(n, o, goal[o])
        c.weight, c.prefer = weight, prefer
        if likelihood == 0.0 and core.spite_knows_it_fails(n, o, goal[o]):
            c.status = NodeStatus.SPITE_PRUNED
            core.stats.spite_prunes += 1
            yield ActionFailed(c.snapshot(), KNOWN_TO_FAIL, (c.id,), core.t(), known=True)
            return
        core.push(c)
        yield Weighted(c.snapshot(), weight, likelihood, path, core.t())

    # -- perturbations (non-monotone problems) -------------------------------------------------

    def perturb(self) -> Iterator[Event]:
        """Move an object of a random grown node to a buffer, and go on below it."""
        core = self.core
        core.stats.perturbations += 1
        grown = (NodeStatus.EXPANDED, NodeStatus.VALIDATED, NodeStatus.PERTURBATION, NodeStatus.CANDIDATE)
        pool = [k for k in core.nodes.values() if k.status in grown and k.arr != tuple(core.problem.goal)]
        if not pool:
            pool = [core.nodes[0]]
        n = pool[int(core.rng.integers(len(pool)))]
        if not n.actual and not (yield from validate(core, n, candidate=False)):
            return
        o, tries = self.moves(n.arr)
        reason = PerturbationFailure.NO_MOTION if tries else PerturbationFailure.NO_BUFFER
        for o, b in tries:
            arr = tuple(b if j == o else p for j, p in enumerate(n.arr))
            if arr in core.alive:
                continue
            assert n.robot is not None  # n is actual
            if core.spite is not None and core.spite_knows_it_fails(n, o, b):
                core.stats.spite_prunes += 1  # a buffer move SPITE knows has no motion: not validated
                continue
            res = core.motion.move(n.arr, n.robot, o, b, core.deadline)
            if isinstance(res, MotionFailure):
                continue
            m = core.new(n, arr, o, NodeStatus.PERTURBATION)
            m.actual, m.robot, m.action = True, res.end_node, res
            core.push(m)
            yield Perturbation(n.id, o, m.snapshot(), b, "", core.t())
            return
        self.failed_from.setdefault(n.arr, set()).add(o)
        yield Perturbation(n.id, o, None, None, reason, core.t())

    def moves(self, arr: Arrangement) -> tuple[int, list[tuple[int, int]]]:
        """The perturbation's object and its (object, buffer) moves to try in order: a random object
        (`perturbed_object`) and up to two random buffers for it."""
        o = self.perturbed_object(arr)
        return o, [(o, b) for b in self.buffers(arr, o)]

    def perturbed_object(self, arr: Arrangement) -> int:
        """A random object not at its goal, preferring those that block another object's grasps or goal
        (LRS's heuristic level 1 ranks objects by such constraints)."""
        core = self.core
        goal = core.problem.goal
        movable = [o for o in range(core.problem.n) if arr[o] != goal[o]]
        blocking: set[int] = set()
        for i in movable:
            v = core.reach.violates(i, arr)
            if v is not None and not v.rule.forward:
                blocking.update(b for b in v.blockers if arr[b] != goal[b])
        pool = sorted(blocking) or movable
        failed = self.failed_from.get(arr, set())
        if failed & set(pool):
            # A blocker whose own way out is blocked fails every time it is chosen (the grasp-only tables
            # name it, but its approach is what collides): after such a failure here, try the others first.
            pool = [o for o in pool if o not in failed] or [o for o in movable if o not in failed] or pool
        return int(pool[int(core.rng.integers(len(pool)))])

    def buffers(self, arr: Arrangement, o: int) -> list[int]:
        """Up to two random free placements o can be moved to, preferring ones that are nobody's goal."""
        core = self.core
        goals = set(core.problem.goal)
        free = [b for b in range(len(core.ws.scene.placements))
                if b not in arr and b != core.problem.goal[o] and core.reach.movable(o, arr, b)]
        preferred = [b for b in free if b not in goals]
        pool = preferred if len(preferred) >= 2 else free
        return [int(b) for b in core.rng.permutation(pool)[:2]] if pool else []
