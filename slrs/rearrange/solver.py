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
can drive it one event at a time; `Solver.run()` drives it to the end.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from slrs.core.errors import SlrsError
from slrs.core.progress import ProgressFn, no_progress
from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.events import (
    ActionFailed,
    ActionValidated,
    CandidatePlan,
    Event,
    Expanded,
    Failed,
    Perturbation,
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
    Counters,
    LazyRoadmap,
    MotionFailure,
    MotionLayer,
    SpitePaths,
    verify_actions,
)
from slrs.rearrange.problem import Problem
from slrs.roadmap.workspace import Workspace

OPEN, EXPANDED, REACH_PRUNED, MOTION_PRUNED = "open", "expanded", "reachability-pruned", "motion-pruned"
CANDIDATE, VALIDATED, PERTURBATION = "candidate", "validated", "perturbation"
ALGORITHMS = ("lrs", "slrs")
NO_PLAN = "no plan within budget"


@dataclass
class _Node:
    id: int
    parent: int | None
    arr: Arrangement
    moved: int | None
    from_p: int | None
    to_p: int | None
    depth: int
    status: str = OPEN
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


def _pairs(n: int, m: int, limit: int) -> list[tuple[int, int]]:
    """Up to `limit` index pairs of an n x m grid, earliest grasps first (i + j ascending)."""
    return sorted(((i, j) for i in range(n) for j in range(m)), key=lambda ij: (ij[0] + ij[1], ij))[:limit]


class _Done(Exception):
    """Raised inside the generator to end the run with a final event."""

    def __init__(self, event: Event) -> None:
        self.event = event


class Solver:
    """One LRS or sLRS query. Deterministic given the seed (unless the budget cuts it short)."""

    def __init__(self, ws: Workspace, problem: Problem, algorithm: str = "slrs", budget_s: float = 30.0,
                 seed: int = 0, spite=None, max_perturbations: int = 100, progress: ProgressFn = no_progress) -> None:
        if algorithm not in ALGORITHMS:
            raise SlrsError(f"unknown algorithm {algorithm!r} (choose one of {', '.join(ALGORITHMS)})")
        if budget_s <= 0:
            raise SlrsError(f"time budget must be positive, got {budget_s}")
        self.ws, self.problem, self.algorithm = ws, problem, algorithm
        self.budget_s, self.seed, self.max_perturbations = float(budget_s), int(seed), int(max_perturbations)
        self.weigh_pairs = 6  # sLRS: (pick, place) grasp pairs whose transfer paths SPITE estimates per action
        self.reach = Reachability(ws.grasps, problem.goal)
        self.counters = Counters()
        self.spite = None
        if algorithm == "slrs":
            if spite is None:
                from slrs.spite.labels import Spite

                spite = Spite.build(ws, progress=progress, use_cache=True)
            self.spite = spite
            finder = self._spite_paths = SpitePaths(ws, problem, spite, self.counters)
        else:
            finder = LazyRoadmap(ws, self.counters)
        self.motion = MotionLayer(ws, problem, self.reach, finder, self.counters)
        self.stats = Stats(algorithm)
        self.nodes: dict[int, _Node] = {}
        self._heap: list[tuple] = []
        self._alive: dict[Arrangement, int] = {}
        self._skipped: dict[Arrangement, list[tuple[int, int]]] = {}
        self._rng = np.random.default_rng(self.seed)
        self._t0 = 0.0
        self._deadline = 0.0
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
            except StopIteration:
                return
            except _Done as d:
                yield d.event
                return
            except BudgetExceeded:
                yield self._failed(NO_PLAN)
                return
            paused = time.perf_counter()
            yield event
            if isinstance(event, (Solved, Failed)):
                return
            away = time.perf_counter() - paused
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

    # -- bookkeeping -----------------------------------------------------------------------

    def _t(self) -> float:
        return time.perf_counter() - self._t0

    def _finish_stats(self) -> Stats:
        s = self.stats
        s.motion_validations = self.counters.exact_checks
        s.action_validations = self.counters.actions
        s.roadmap_queries = self.counters.queries
        s.motion_s = self.counters.seconds
        s.total_s = self._t()
        s.search_s = max(0.0, s.total_s - s.motion_s)
        s.nodes = len(self.nodes)
        return s

    def _failed(self, reason: str) -> Failed:
        s = self._finish_stats()
        s.solved, s.reason = False, reason
        return Failed(reason, s, self._t())

    def _new(self, parent: _Node | None, arr: Arrangement, moved: int | None, status: str) -> _Node:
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
            raise _Done(self._failed(NO_PLAN))

    # -- the search ----------------------------------------------------------------------

    def _search(self) -> Iterator[Event]:
        root = self._new(None, tuple(self.problem.start), None, OPEN)
        root.actual, root.robot = True, int(self.ws.roadmap.home_node)
        self._push(root)
        goal = tuple(self.problem.goal)
        while True:
            self._check_time()
            if not self._heap:
                if self.stats.perturbations >= self.max_perturbations:
                    raise _Done(self._failed(f"{NO_PLAN} (the search is exhausted after the limit of "
                                             f"{self.max_perturbations} perturbations)"))
                yield from self._perturb()
                continue
            _, _, nid = heapq.heappop(self._heap)
            n = self.nodes[nid]
            if not n.queued or n.status in (MOTION_PRUNED, REACH_PRUNED):
                continue
            n.queued = False
            if n.arr == goal:
                if (yield from self._validate(n, candidate=True)):
                    yield self._solved(n)
                    return
                continue
            yield from self._expand(n)

    def _expand(self, n: _Node) -> Iterator[Event]:
        if n.status == OPEN:
            n.status = EXPANDED
        self.stats.expansions += 1
        yield Expanded(n.snapshot(), self._t())
        for o in range(self.problem.n):
            if n.arr[o] != self.problem.goal[o]:
                yield from self._child(n, o)

    def _child(self, n: _Node, o: int) -> Iterator[Event]:
        arr = tuple(self.problem.goal[o] if j == o else p for j, p in enumerate(n.arr))
        if arr in self._alive:
            self._skipped.setdefault(arr, []).append((n.id, o))
            return
        c = self._new(n, arr, o, OPEN)
        v = self.reach.violates(o, n.arr)
        if v is not None:
            c.status = REACH_PRUNED
            self.stats.reachability_prunes += 1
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
        others = [p for j, p in enumerate(n.arr) if j != o]
        picks = self.reach.free_grasps(n.arr[o], others)
        places = self.reach.free_grasps(self.problem.goal[o], others, carrying=True)
        self._spite_paths.arrange(n.arr, o)
        rm = self.ws.roadmap
        best = (0.0, None, None)
        for i, j in _pairs(len(picks), len(places), self.weigh_pairs):
            g, g2 = int(picks[i]), int(places[j])
            est = self.spite.best_path(int(rm.pregrasp_node[g]), int(rm.pregrasp_node[g2]), held=True)
            if est is not None and est.likelihood > best[0]:
                best = (float(est.likelihood), tuple(int(x) for x in est.nodes), (g, g2))
            if best[0] >= 1.0:
                break
        lik, path, prefer = best
        return (1.0 / lik if lik > 0 else float("inf")), lik, path, prefer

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
            self.stats.candidates += 1
            n.status = CANDIDATE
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
            c.status = VALIDATED
            yield ActionValidated(c.snapshot(), res, self._t())
        return True

    def _motion_prune(self, c: _Node) -> list[int]:
        self.stats.motion_prunes += 1
        stack, out = [c.id], []
        while stack:
            k = self.nodes[stack.pop()]
            if k.status != REACH_PRUNED:
                k.status, k.queued = MOTION_PRUNED, False
                if self._alive.get(k.arr) == k.id:
                    del self._alive[k.arr]
            out.append(k.id)
            stack.extend(k.children)
        return out

    def _revive(self, arr: Arrangement) -> Iterator[Event]:
        """Children skipped as duplicates of a now-pruned arrangement get their chance."""
        for pid, o in self._skipped.pop(arr, []):
            p = self.nodes[pid]
            if p.status not in (MOTION_PRUNED, REACH_PRUNED) and arr not in self._alive:
                yield from self._child(p, o)

    # -- perturbations (non-monotone problems) ---------------------------------------------

    def _perturb(self) -> Iterator[Event]:
        self.stats.perturbations += 1
        pool = [k for k in self.nodes.values() if k.status in (EXPANDED, VALIDATED, PERTURBATION, CANDIDATE)
                and k.arr != tuple(self.problem.goal)]
        if not pool:
            pool = [self.nodes[0]]
        n = pool[int(self._rng.integers(len(pool)))]
        if not n.actual and not (yield from self._validate(n, candidate=False)):
            return
        o = self._perturbed_object(n.arr)
        tries = self._buffers(n.arr, o)
        reason = "no reachable free buffer placement" if not tries else "no motion to either buffer"
        for b in tries:
            arr = tuple(b if j == o else p for j, p in enumerate(n.arr))
            if arr in self._alive:
                continue
            res = self.motion.move(n.arr, n.robot, o, b, self._deadline)
            if isinstance(res, MotionFailure):
                continue
            m = self._new(n, arr, o, PERTURBATION)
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
            if v is not None and not v.rule.startswith("forward"):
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
            return self._failed("the plan failed the final exact check: " + "; ".join(errors[:3]))
        s = self._finish_stats()
        s.solved, s.plan_length = True, len(actions)
        return Solved(Plan(self.problem, self.algorithm, actions, [b.id for b in branch]), s, self._t())
