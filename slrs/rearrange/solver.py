"""LRS and sLRS (Markowicz et al., II.B-II.D): a lazy search tree over arrangements, as an event stream.

Both algorithms run the same code; only `_weigh` differs:

- the tree is rooted at the start arrangement; an action moves one object to
  its goal; reachability-pruned actions are recorded and never expanded;
- open nodes are expanded deepest first (LRS's depth-first search) and, among
  equally deep nodes, lowest weight first. LRS weighs every action 1 (so it
  explores in object order, as the original); sLRS updates SPITE for the
  tentative arrangement, asks for the moved object's transfer path and weighs the
  action by 1 / (valid-edge ratio of that path);
- reaching the goal arrangement gives a candidate plan, validated action by
  action from the nearest already-validated ancestor; a failed action prunes its
  subtree (a motion prune) and the search resumes;
- when no open node is left, LRS's perturbation: a random node of the tree (its
  branch validated first), a random object not at its goal, moved to a random
  free buffer placement (motion-validated, at most two buffers), and the search
  continues below it; at most `max_perturbations`.

`Solver.events()` yields one typed event per step, so a caller (the workbench)
can drive it one event at a time; `Solver.run()` drives it to the end, and
`Solver.stats()` is a snapshot of the statistics at any point. sLRS needs a
SPITE built by the caller (`Spite.build(ws)`), which it then updates.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from slrs.core.errors import SlrsError
from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.events import (
    NO_PLAN,
    ActionFailed,
    ActionValidated,
    Algorithm,
    CandidatePlan,
    Event,
    Expanded,
    Failed,
    FailureKind,
    NodeStatus,
    Perturbation,
    PerturbationFailure,
    Plan,
    ReachabilityPruned,
    Solved,
    Stats,
    TreeNode,
    Weighted,
)
from slrs.rearrange.motion import (
    ActionMotions,
    BudgetExceeded,
    LazyRoadmap,
    MotionFailure,
    MotionLayer,
    PathFinder,
    SpitePaths,
    verify_actions,
)
from slrs.rearrange.problem import Problem
from slrs.rearrange.weighting import MAX_PAIRS, transfer_estimate
from slrs.roadmap.lazy import EdgeValidator
from slrs.roadmap.workspace import Workspace

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

# The statuses under their old names (the workbench imports these).
OPEN, EXPANDED, REACH_PRUNED, MOTION_PRUNED = (NodeStatus.OPEN, NodeStatus.EXPANDED, NodeStatus.REACH_PRUNED,
                                               NodeStatus.MOTION_PRUNED)
CANDIDATE, VALIDATED, PERTURBATION = NodeStatus.CANDIDATE, NodeStatus.VALIDATED, NodeStatus.PERTURBATION
ALGORITHMS = tuple(a.value for a in Algorithm)
_PRUNED = (NodeStatus.MOTION_PRUNED, NodeStatus.REACH_PRUNED)


@dataclass
class _Node:
    id: int
    parent: int | None
    arr: Arrangement
    moved: int | None
    from_p: int | None
    to_p: int | None
    depth: int
    status: NodeStatus = NodeStatus.OPEN
    weight: float = 1.0
    queued: bool = False
    actual: bool = False  # its action has validated motions (or it is the root)
    robot: int | None = None  # roadmap node of the arm after the action (actual nodes only)
    action: ActionMotions | None = None
    prefer: tuple[int, int] | None = None
    children: list[int] = field(default_factory=list)

    def snapshot(self) -> TreeNode:
        return TreeNode(self.id, self.parent, self.arr, self.moved, self.from_p, self.to_p, self.depth,
                        self.status, self.weight)


class Solver:
    """One LRS or sLRS query. Deterministic given the seed (unless the budget cuts it short).

    sLRS needs `spite`, a SPITE of the same workspace (`Spite.build(ws)`); the solver moves its
    objects as it goes. LRS ignores it.
    """

    def __init__(self, ws: Workspace, problem: Problem, algorithm: str = "slrs", budget_s: float = 30.0,
                 seed: int = 0, spite: Spite | None = None, max_perturbations: int = 100) -> None:
        if algorithm not in ALGORITHMS:
            raise SlrsError(f"unknown algorithm {algorithm!r} (choose one of {', '.join(ALGORITHMS)})")
        if budget_s <= 0:
            raise SlrsError(f"time budget must be positive, got {budget_s}")
        self.algorithm = Algorithm(algorithm)
        if self.algorithm == Algorithm.SLRS and spite is None:
            raise SlrsError("sLRS needs a SPITE of the workspace: Solver(ws, problem, 'slrs', spite=Spite.build(ws))")
        self.ws, self.problem = ws, problem
        self.budget_s, self.seed, self.max_perturbations = float(budget_s), int(seed), int(max_perturbations)
        self.weigh_pairs = MAX_PAIRS  # sLRS: (pick, place) grasp pairs whose transfer paths SPITE estimates per action
        self.reach = Reachability(ws.grasps, problem.goal, problem.shapes)
        self.validator = EdgeValidator(ws)  # counts every exact edge check of this query
        self.spite = spite if self.algorithm == Algorithm.SLRS else None
        finder: PathFinder
        if self.spite is not None:
            finder = SpitePaths(ws, problem, self.spite, self.validator)
        else:
            finder = LazyRoadmap(ws, self.validator, problem=problem)
        self.motion = MotionLayer(ws, problem, self.reach, finder, self.validator)
        self._stats = Stats(self.algorithm)  # the search's own counts; the rest is read from its parts
        self._final: Stats | None = None
        self.nodes: dict[int, _Node] = {}
        self._heap: list[tuple] = []
        self._alive: dict[Arrangement, int] = {}
        self._skipped: dict[Arrangement, list[tuple[int, int]]] = {}
        self._rng = np.random.default_rng(self.seed)
        self._t0 = 0.0
        self._deadline = 0.0
        self._paused: float | None = None  # when the caller took the current event
        self._started = False

    # -- public ----------------------------------------------------------------------------

    def events(self) -> Iterator[Event]:
        """The solver's work, one event at a time; the last event is Solved or Failed.

        Time spent by the caller between events (a user stepping in the workbench) does not
        count against the budget or in the statistics.
        """
        if self._started:
            raise SlrsError("a Solver runs once; make a new one for another query")
        self._started = True
        self._t0 = time.perf_counter()
        self._deadline = self._t0 + self.budget_s
        inner = self._search()
        while True:
            try:
                event = next(inner)
            except StopIteration as end:  # the search returned its final event
                yield self._end(end.value)
                return
            except BudgetExceeded:
                yield self._end(self._failed(NO_PLAN, FailureKind.BUDGET))
                return
            self._paused = time.perf_counter()
            yield event
            away = time.perf_counter() - self._paused
            self._paused = None
            self._t0 += away
            self._deadline += away

    def run(self) -> Solved | Failed:
        """Drive the search to the end and return its final event."""
        last = None
        for last in self.events():
            pass
        return last

    def tree(self) -> list[TreeNode]:
        """Snapshots of every node created so far, by id."""
        return [n.snapshot() for n in self.nodes.values()]

    def stats(self) -> Stats:
        """The statistics so far (a copy): while the run is paused between events, or final once it ended.

        Times count only the solver's own work, not the caller's pauses.
        """
        if self._final is not None:
            return replace(self._final)
        motion = self.motion
        total = self._t() if self._started else 0.0
        return replace(self._stats, motion_validations=self.validator.checks, action_validations=motion.actions,
                       roadmap_queries=motion.finder.searches, motion_s=motion.seconds, total_s=total,
                       search_s=max(0.0, total - motion.seconds), nodes=len(self.nodes))

    # -- bookkeeping -----------------------------------------------------------------------

    def _t(self) -> float:
        now = time.perf_counter() if self._paused is None else self._paused
        return now - self._t0

    def _end(self, final: Solved | Failed) -> Solved | Failed:
        self._final = final.stats
        return final

    def _failed(self, reason: str, kind: FailureKind) -> Failed:
        s = replace(self.stats(), solved=False, reason=reason)
        return Failed(reason, s, s.total_s, kind)

    def _new(self, parent: _Node | None, arr: Arrangement, moved: int | None, status: NodeStatus) -> _Node:
        n = _Node(len(self.nodes), None if parent is None else parent.id, arr, moved,
                  None if parent is None or moved is None else parent.arr[moved],
                  None if moved is None else arr[moved], 0 if parent is None else parent.depth + 1, status)
        self.nodes[n.id] = n
        if parent is not None:
            parent.children.append(n.id)
        return n

    def _push(self, n: _Node) -> None:
        n.queued = True
        self._alive[n.arr] = n.id
        heapq.heappush(self._heap, (-n.depth, n.weight, n.id))

    def _check_time(self) -> None:
        if time.perf_counter() > self._deadline:
            raise BudgetExceeded("time budget exhausted during the search")

    # -- the search ----------------------------------------------------------------------

    def _search(self) -> Generator[Event, None, Solved | Failed]:
        """The events of the search; returns the final one (a BudgetExceeded ends it from anywhere)."""
        root = self._new(None, tuple(self.problem.start), None, NodeStatus.OPEN)
        root.actual, root.robot = True, int(self.ws.roadmap.home_node)
        self._push(root)
        goal = tuple(self.problem.goal)
        while True:
            self._check_time()
            if not self._heap:
                if self._stats.perturbations >= self.max_perturbations:
                    return self._failed(f"{NO_PLAN} (the search is exhausted after the limit of "
                                        f"{self.max_perturbations} perturbations)", FailureKind.EXHAUSTED)
                yield from self._perturb()
                continue
            _, _, nid = heapq.heappop(self._heap)
            n = self.nodes[nid]
            if not n.queued or n.status in _PRUNED:
                continue
            n.queued = False
            if n.arr == goal:
                if (yield from self._validate(n, candidate=True)):
                    return self._solved(n)
                continue
            yield from self._expand(n)

    def _expand(self, n: _Node) -> Iterator[Event]:
        if n.status == NodeStatus.OPEN:
            n.status = NodeStatus.EXPANDED
        self._stats.expansions += 1
        yield Expanded(n.snapshot(), self._t())
        for o in range(self.problem.n):
            if n.arr[o] != self.problem.goal[o]:
                yield from self._child(n, o)

    def _child(self, n: _Node, o: int) -> Iterator[Event]:
        arr = tuple(self.problem.goal[o] if j == o else p for j, p in enumerate(n.arr))
        if arr in self._alive:
            self._skipped.setdefault(arr, []).append((n.id, o))
            return
        c = self._new(n, arr, o, NodeStatus.OPEN)
        v = self.reach.violates(o, n.arr)
        if v is not None:
            c.status = NodeStatus.REACH_PRUNED
            self._stats.reachability_prunes += 1
            names = [p.name for p in self.ws.scene.placements]
            yield ReachabilityPruned(c.snapshot(), v.describe(self.problem.names, names), self._t())
            return
        self._check_time()
        weight, likelihood, path, prefer = self._weigh(n, o)
        c.weight, c.prefer = weight, prefer
        self._push(c)
        yield Weighted(c.snapshot(), weight, likelihood, path, self._t())

    def _weigh(self, n: _Node, o: int) -> tuple[float, float | None, tuple[int, ...] | None, tuple[int, int] | None]:
        """(weight, likelihood, SPITE path, preferred grasp pair). The one place LRS and sLRS differ."""
        if self.spite is None:
            return 1.0, None, None, None
        est = transfer_estimate(self.ws, self.spite, self.problem.names, n.arr, o, self.problem.goal[o],
                                self.reach, self.weigh_pairs, self.problem.shapes)
        return est.weight, est.likelihood, est.nodes, est.grasps

    # -- motion validation -----------------------------------------------------------------

    def _branch(self, n: _Node) -> list[_Node]:
        out = [n]
        while out[-1].parent is not None:
            out.append(self.nodes[out[-1].parent])
        return out[::-1]

    def _validate(self, n: _Node, candidate: bool) -> Iterator[Event]:
        """Validate the branch to n from its nearest actual ancestor. True if every action has motions."""
        branch = self._branch(n)
        if candidate:
            self._stats.candidates += 1
            n.status = NodeStatus.CANDIDATE
            yield CandidatePlan(tuple(b.id for b in branch), self._t())
        for c in branch:
            if c.actual:
                continue
            p = self.nodes[c.parent]
            res = self.motion.move(p.arr, p.robot, c.moved, c.to_p, self._deadline, c.prefer)
            if isinstance(res, MotionFailure):
                pruned = self._motion_prune(c)
                yield ActionFailed(c.snapshot(), res.reason, tuple(pruned), self._t())
                for arr in {self.nodes[i].arr for i in pruned}:
                    yield from self._revive(arr)
                return False
            c.actual, c.robot, c.action = True, res.end_node, res
            c.status = NodeStatus.VALIDATED
            yield ActionValidated(c.snapshot(), res, self._t())
        return True

    def _motion_prune(self, c: _Node) -> list[int]:
        self._stats.motion_prunes += 1
        stack, out = [c.id], []
        while stack:
            k = self.nodes[stack.pop()]
            if k.status != NodeStatus.REACH_PRUNED:
                k.status, k.queued = NodeStatus.MOTION_PRUNED, False
                if self._alive.get(k.arr) == k.id:
                    del self._alive[k.arr]
            out.append(k.id)
            stack.extend(k.children)
        return out

    def _revive(self, arr: Arrangement) -> Iterator[Event]:
        """Children skipped as duplicates of a now-pruned arrangement get their chance."""
        for pid, o in self._skipped.pop(arr, []):
            p = self.nodes[pid]
            if p.status not in _PRUNED and arr not in self._alive:
                yield from self._child(p, o)

    # -- perturbations (non-monotone problems) ---------------------------------------------

    def _perturb(self) -> Iterator[Event]:
        self._stats.perturbations += 1
        grown = (NodeStatus.EXPANDED, NodeStatus.VALIDATED, NodeStatus.PERTURBATION, NodeStatus.CANDIDATE)
        pool = [k for k in self.nodes.values() if k.status in grown and k.arr != tuple(self.problem.goal)]
        if not pool:
            pool = [self.nodes[0]]
        n = pool[int(self._rng.integers(len(pool)))]
        if not n.actual and not (yield from self._validate(n, candidate=False)):
            return
        o = self._perturbed_object(n.arr)
        tries = self._buffers(n.arr, o)
        reason = PerturbationFailure.NO_MOTION if tries else PerturbationFailure.NO_BUFFER
        for b in tries:
            arr = tuple(b if j == o else p for j, p in enumerate(n.arr))
            if arr in self._alive:
                continue
            res = self.motion.move(n.arr, n.robot, o, b, self._deadline)
            if isinstance(res, MotionFailure):
                continue
            m = self._new(n, arr, o, NodeStatus.PERTURBATION)
            m.actual, m.robot, m.action = True, res.end_node, res
            self._push(m)
            yield Perturbation(n.id, o, m.snapshot(), b, "", self._t())
            return
        yield Perturbation(n.id, o, None, None, reason, self._t())

    def _perturbed_object(self, arr: Arrangement) -> int:
        """A random object not at its goal, preferring those that block another object's grasps or goal
        (LRS's heuristic level 1 ranks objects by such constraints)."""
        goal = self.problem.goal
        movable = [o for o in range(self.problem.n) if arr[o] != goal[o]]
        blocking = set()
        for i in movable:
            v = self.reach.violates(i, arr)
            if v is not None and not v.rule.forward:
                blocking.update(b for b in v.blockers if arr[b] != goal[b])
        pool = sorted(blocking) or movable
        return int(pool[int(self._rng.integers(len(pool)))])

    def _buffers(self, arr: Arrangement, o: int) -> list[int]:
        """Up to two random free placements o can be moved to, preferring ones that are nobody's goal."""
        goals = set(self.problem.goal)
        free = [b for b in range(len(self.ws.scene.placements))
                if b not in arr and b != self.problem.goal[o] and self.reach.movable(o, arr, b)]
        preferred = [b for b in free if b not in goals]
        pool = preferred if len(preferred) >= 2 else free
        return [int(b) for b in self._rng.permutation(pool)[:2]] if pool else []

    # -- the end ----------------------------------------------------------------------------

    def _solved(self, leaf: _Node) -> Solved | Failed:
        branch = self._branch(leaf)[1:]
        actions = [b.action for b in branch]
        errors = verify_actions(self.ws, self.problem, actions)
        if errors:
            return self._failed("the plan failed the final exact check: " + "; ".join(errors[:3]),
                                FailureKind.FINAL_CHECK)
        s = replace(self.stats(), solved=True, plan_length=len(actions))
        return Solved(Plan(self.problem, self.algorithm, actions, [b.id for b in branch]), s, s.total_s)
