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
- sLRS prunes a move when it generates it if SPITE already knows it has no motion
  (weighting.known_to_fail: edges found colliding, with the same objects in the
  way, cut off every way to do it): a SPITE prune, counted apart from motion prunes
  (a perturbation skips such a buffer move the same way);
- when no open node is left, LRS's perturbation: a random node of the tree (its
  branch validated first), a random object not at its goal, moved to a random
  free buffer placement (motion-validated, at most two buffers), and the search
  continues below it; at most `max_perturbations`.

Three strategies for getting objects out of each other's way (`strategy`):

- "random": LRS's perturbations as above (the baseline);
- "spite": the paper's future work. The perturbed object is the one whose
  removal frees the most of what is still pending: grasps of the other objects'
  pending picks and places it blocks (reachability tables) plus the share of
  their SPITE transfer paths it makes unknown; the buffer is the free placement
  blocking the fewest pending grasps and goals, ties broken by the highest SPITE
  likelihood for the move;
- "buffers": no perturbations. A best-first search over arrangements where
  moving any reachable object to any free placement is an action like moving
  one to its goal, ordered by actions so far + 2 x an admissible lower bound on
  the actions still needed (taskmodel.TaskModel.lower_bound: objects not at
  goal, cycles of the who-must-move-first graph, objects at their goal that
  block a pending grasp). sLRS weighs an action when it is first taken out of
  the queue (lazily: only actions the search gets to; with SPITE's labels of a
  cached object-free transfer path, weighting.FixedPathEstimator, since this
  search weighs far more actions than LRS's tree) and
  puts it back with its weight as a penalty if that makes it no longer the best. Candidate plans are validated
  lazily as above; a move whose motions fail is remembered with the placements occupied around it, and
  the same move among a superset of them is never queued again (more objects only take grasps and
  roadmap edges away; `Stats.learned_prunes` counts these), while the arrangements of the pruned
  subtree stay reachable by other moves.

`reachability` chooses the constraint tables ("approach", the default, or "grasp",
the paper's); with "grasp", sLRS's SPITE estimate covers the whole action (transit,
approaches and transfer), since the tables no longer vouch for the approaches.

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
from slrs.rearrange.blockers import BlockerFinder
from slrs.rearrange.constraints import REACHABILITY_MODES, Arrangement, Reachability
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
    Strategy,
    TreeNode,
    Weighted,
)
from slrs.rearrange.motion import (
    ActionMotions,
    BudgetExceeded,
    LazyRoadmap,
    MotionFailure,
    MotionLayer,
    MotionStage,
    PathFinder,
    SpitePaths,
    arrange_spite,
    verify_actions,
)
from slrs.rearrange.problem import Problem
from slrs.rearrange.staged import StagedPlanner, apply, improve, occupancy_reachable, optimum, rebuffer
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.weighting import (
    MAX_PAIRS,
    FixedPathEstimator,
    action_estimate,
    known_to_fail,
    transfer_estimate,
)
from slrs.roadmap.lazy import EdgeValidator
from slrs.workspace import Workspace

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

# The statuses under their old names (the workbench imports these).
OPEN, EXPANDED, REACH_PRUNED, MOTION_PRUNED = (NodeStatus.OPEN, NodeStatus.EXPANDED, NodeStatus.REACH_PRUNED,
                                               NodeStatus.MOTION_PRUNED)
SPITE_PRUNED = NodeStatus.SPITE_PRUNED
CANDIDATE, VALIDATED, PERTURBATION = NodeStatus.CANDIDATE, NodeStatus.VALIDATED, NodeStatus.PERTURBATION
ALGORITHMS = tuple(a.value for a in Algorithm)
STRATEGIES = tuple(s.value for s in Strategy)
HEURISTIC_WEIGHT = 2.0  # "buffers": f = actions so far + this x the lower bound on the actions left
# "buffers" with sLRS: f += penalty x (min(weight, cap) - 1); 0: weights only break ties
WEIGHT_PENALTY, WEIGHT_CAP = 0.0, 10.0
KNOWN_TO_FAIL = ("SPITE already knows it has no motion: every roadmap way is cut by edges found colliding "
                 "with these objects standing where they are now (pruned without motion validation)")
SHORTEN_ROUNDS = 4  # the plan-shortening pass on a validated plan: at most this many shorter candidates
# The shortening pass's search for the task-level optimum, in successors its A* generates over all rounds
# (about 15 us each in Python at 9 objects on shelf_3x6, idle; more with more objects): first a probe, then the rest
# only if the bound the probe proved is within OPTIMUM_GAP actions of the shortcut plan (on 12-object or wide
# shelves it is not: A* would spend the budget there without finishing, so the pass stops looking for the optimum).
OPTIMUM_WORK, OPTIMUM_PROBE, OPTIMUM_GAP = 600_000, 50_000, 5
# "staged": a re-plan under learned blockers may spend this many times the first plan's A* expansions (at least
# the minimum) before planning without them
BLOCKER_PLAN_FACTOR, BLOCKER_PLAN_MIN = 3, 2000
_PRUNED = (NodeStatus.MOTION_PRUNED, NodeStatus.REACH_PRUNED, NodeStatus.SPITE_PRUNED)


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
    h: float = 0.0  # "buffers": lower bound on the actions still needed from here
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
                 seed: int = 0, spite: Spite | None = None, max_perturbations: int = 100,
                 strategy: str = "random", reachability: str | None = None,
                 max_expansions: int | None = None) -> None:
        if algorithm not in ALGORITHMS:
            raise SlrsError(f"unknown algorithm {algorithm!r} (choose one of {', '.join(ALGORITHMS)})")
        if strategy not in STRATEGIES:
            raise SlrsError(f"unknown strategy {strategy!r} (choose one of {', '.join(STRATEGIES)})")
        mode = ws.scene.planner.reachability if reachability is None else reachability
        if mode not in REACHABILITY_MODES:
            raise SlrsError(f"unknown reachability mode {mode!r} (choose one of {', '.join(REACHABILITY_MODES)})")
        if not budget_s > 0:
            raise SlrsError(f"time budget must be positive, got {budget_s}")
        if max_expansions is not None and max_expansions <= 0:
            raise SlrsError(f"expansion budget must be positive, got {max_expansions}")
        self.algorithm, self.strategy = Algorithm(algorithm), Strategy(strategy)
        if self.algorithm == Algorithm.SLRS and spite is None:
            raise SlrsError("sLRS needs a SPITE of the workspace: Solver(ws, problem, 'slrs', spite=Spite.build(ws))")
        if self.strategy == Strategy.SPITE and spite is None:
            raise SlrsError("the 'spite' strategy needs a SPITE of the workspace: Solver(..., spite=Spite.build(ws))")
        self.ws, self.problem = ws, problem
        self.budget_s, self.seed, self.max_perturbations = float(budget_s), int(seed), int(max_perturbations)
        # A bound on the search's work (Stats.expansions) that, unlike the time budget, does not depend on the
        # machine's load: a query that passes it fails as one that runs out of time does. It is checked where the
        # time is (between steps, and every 256 A* expansions while the staged planner plans), so a query may
        # go a little past it, by the same amount on every run.
        self.max_expansions = max_expansions
        self.weigh_pairs = MAX_PAIRS  # sLRS: (pick, place) grasp pairs whose transfer paths SPITE estimates per action
        self.reach = Reachability(ws.grasps, problem.goal, problem.shapes, mode)
        self.task = TaskModel(self.reach)
        self.validator = EdgeValidator(ws)  # counts every exact edge check of this query
        self.spite = spite if self.algorithm == Algorithm.SLRS else None
        self._guide = spite if self.strategy == Strategy.SPITE else None  # SPITE that chooses perturbations
        finder: PathFinder
        if self.spite is not None:
            finder = SpitePaths(ws, problem, self.spite, self.validator)
        else:
            finder = LazyRoadmap(ws, self.validator, problem=problem)
        self.motion = MotionLayer(ws, problem, self.reach, finder, self.validator, commit_pick=mode == "grasp")
        start = tuple(problem.start)
        self._stats = Stats(self.algorithm, strategy=self.strategy.value, reachability=mode,
                            objects_to_move=sum(a != b for a, b in zip(problem.start, problem.goal)),
                            lower_bound=self.task.lower_bound(start))  # the search's own counts
        self._final: Stats | None = None
        self.nodes: dict[int, _Node] = {}
        self._heap: list[tuple] = []
        self._heap2: list[tuple] = []  # "buffers": the second queue (by the blocking estimate)
        self._h_memo: tuple[dict[Arrangement, float], dict[Arrangement, float]] = ({}, {})
        self._alive: dict[Arrangement, int] = {}
        self._skipped: dict[Arrangement, list[tuple[int, int, int]]] = {}  # arr -> (parent, object, target)
        self._rng = np.random.default_rng(self.seed)
        # "buffers": shallowest depth each arrangement was queued at, and from which parent
        self._queued_depth: dict[Arrangement, tuple[int, int]] = {}
        # "buffers": moves (object, from, to) whose motions failed, with the occupancy (bitmask) they failed among
        self._move_fails: dict[tuple[int, int, int], list[int]] = {}
        # the same moves (target -1: any) -> placements that must all be empty before they are tried again
        # (the objects found in the way of their failed motions; slrs.rearrange.blockers, needs a SPITE)
        self._must_clear: dict[tuple[int, int, int], int] = {}
        # (object, from) -> the targets (>= 0) with entries in _move_fails (and so maybe in _must_clear)
        self._learned_to: dict[tuple[int, int], set[int]] = {}
        self._blocker_finder: BlockerFinder | None = None
        self._blockers_on = True  # off while the staged planner plans without them (they left no plan)
        self._plan_cost = 0  # A* expansions of the first staged plan (bounds the tries with learned blockers)
        self._seq = 0
        self._fixed: FixedPathEstimator | None = None  # "buffers" with sLRS: the cheap per-move weights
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
        end: Solved | Failed | None = None
        for event in self.events():
            if isinstance(event, Solved | Failed):
                end = event
        assert end is not None, "events() always ends with Solved or Failed"
        return end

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

    def _key(self, n: _Node, qi: int = 0) -> tuple:
        if self.strategy == Strategy.BUFFERS:
            penalty = WEIGHT_PENALTY * (min(n.weight, WEIGHT_CAP) - 1.0)
            h = n.h if qi == 0 else self._estimate(1, n.arr)
            return (n.depth + HEURISTIC_WEIGHT * h + penalty, -n.depth, n.weight + 0.0, n.id)
        return (-n.depth, n.weight, n.id)

    def _push(self, n: _Node, qi: int = 0) -> None:
        n.queued = True
        self._alive[n.arr] = n.id
        heapq.heappush(self._heap2 if qi else self._heap, self._key(n, qi))

    def _check_time(self, expansions: int = 0) -> None:
        """End the search (BudgetExceeded) once its time or its expansion budget is spent; `expansions`
        is a running count the statistics do not hold yet (the staged planner's A* while it plans)."""
        if time.perf_counter() > self._deadline:
            raise BudgetExceeded("time budget exhausted during the search")
        if self.max_expansions is not None and max(expansions, self._stats.expansions) > self.max_expansions:
            raise BudgetExceeded("expansion budget exhausted during the search")

    # -- the search ----------------------------------------------------------------------

    def _search(self) -> Generator[Event, None, Solved | Failed]:
        """The events of the search; returns the final one (a BudgetExceeded ends it from anywhere)."""
        root = self._new(None, tuple(self.problem.start), None, NodeStatus.OPEN)
        root.actual, root.robot = True, int(self.ws.roadmap.home_node)
        if self.strategy == Strategy.BUFFERS:
            return (yield from self._search_buffers(root))
        if self.strategy == Strategy.STAGED:
            return (yield from self._search_staged(root))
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

    def _search_buffers(self, root: _Node) -> Generator[Event, None, Solved | Failed]:
        """The "buffers" strategy: best-first over arrangements, buffer moves included (see the module doc).

        Children are queued as moves and become tree nodes only when the search takes them out
        of a queue (most never are), so the tree shows the moves the search actually tried. Two
        queues, taken in turn: one ordered by the admissible bound, one by the blocking estimate.
        A move is queued with its parent's estimate and evaluated when first taken out.
        """
        root.h = self._stats.lower_bound
        self._push(root)
        goal = tuple(self.problem.goal)
        turn = 0
        while True:
            self._check_time()
            if not self._heap and not self._heap2:
                return self._failed(f"{NO_PLAN} (every arrangement reachable under the constraints was searched)",
                                    FailureKind.EXHAUSTED)
            qi = turn % 2 if self._heap and self._heap2 else (0 if self._heap else 1)
            turn += 1
            heap = self._heap2 if qi else self._heap
            entry = heapq.heappop(heap)
            if len(entry) == 4:  # a tree node
                n = self.nodes[entry[-1]]
                if not n.queued or n.status in _PRUNED:
                    continue
            else:  # a queued move: (f, -depth, weight, seq, parent, object, target, arrangement, evaluated)
                *_, pid, o, to, arr, evaluated = entry
                p = self.nodes[pid]
                if p.status in _PRUNED:
                    continue
                if self._known_to_fail(o, p.arr[o], to, self.task.occupancy(p.arr) & ~(1 << p.arr[o])):
                    continue  # failed meanwhile (the same move queued in the other queue, or among fewer objects)
                if arr in self._alive:
                    if self.nodes[self._alive[arr]].parent != pid:  # (not the same move from the other queue)
                        self._skipped.setdefault(arr, []).append((pid, o, to))
                    continue
                if not evaluated:
                    key = (entry[1] * -1 + HEURISTIC_WEIGHT * self._estimate(qi, arr), entry[1], 1.0)
                    if heap and key > tuple(heap[0][:3]):
                        heapq.heappush(heap, (*key, *entry[3:-1], True))
                        continue
                n = self._new(p, arr, o, NodeStatus.OPEN)
                n.h = self._estimate(0, arr)
                if self.spite is not None:
                    event, key = self._weigh_lazily(n, qi)
                    yield event
                    if heap and key > tuple(heap[0][:3]):
                        self._push(n, qi)  # no longer the best: back in the queue with its weight
                        continue
                self._alive[arr] = n.id
                if self.spite is None:
                    yield Weighted(n.snapshot(), 1.0, None, None, self._t())
            n.queued = False
            if n.arr == goal:
                if (yield from self._validate(n, candidate=True)):
                    return (yield from self._shorten_validated(n))
                continue
            yield from self._expand_buffers(n)

    def _search_staged(self, root: _Node) -> Generator[Event, None, Solved | Failed]:
        """The "staged" strategy: a goal-by-goal task plan (slrs.rearrange.staged) from the deepest
        validated node, made into a branch of the tree and validated lazily as a candidate plan; a
        move whose motions fail is learned (never planned again among a superset of the objects it
        failed among) and the rest planned again, from the nearest validated ancestor that has a plan."""
        planner = StagedPlanner(self.task, allowed=self._allowed, check=lambda: self._check_time(planner.expansions),
                                clear=self._clear_first,
                                forbidden=self._forbidden)
        goal = tuple(self.problem.goal)
        n = root
        while True:
            self._check_time()
            moves, start, named = self._staged_plan(planner, n)
            if moves is None:
                if occupancy_reachable(self.task, tuple(self.problem.start), goal) is False:
                    return self._failed("no plan exists: the goal's occupied placements cannot be reached from the "
                                        "start's under the reachability constraints", FailureKind.EXHAUSTED)
                return self._failed(f"{NO_PLAN} (the goal-by-goal planner found no plan under the reachability "
                                    f"constraints and the motions learned to fail)", FailureKind.EXHAUSTED)
            if self.spite is not None:
                self._blockers_on = named  # buffers re-chosen under the rules the plan was made with
                try:
                    moves = rebuffer(self.task, start.arr, moves, self._buffer_score, self._allowed)
                finally:
                    self._blockers_on = True
            leaf = yield from self._grow(start, moves)
            if (yield from self._validate(leaf, candidate=True)):
                return (yield from self._shorten_validated(leaf))
            n = next(a for a in reversed(self._branch(leaf)) if a.actual)

    def _staged_plan(self, planner: StagedPlanner, n: _Node) -> tuple[list[tuple[int, int]] | None, _Node, bool]:
        """A task plan from n's deepest validated ancestor: (moves, the node they start from, whether
        the learned blockers were kept). With learned blockers, first a plan that clears them, from the
        deepest validated node and within a bounded effort (they are a generalisation and may leave no
        plan); then, and without them, from the deepest validated ancestor that has a plan."""
        actual = [a for a in reversed(self._branch(n)) if a.actual]
        if self._must_clear:
            limit = max(BLOCKER_PLAN_MIN, BLOCKER_PLAN_FACTOR * self._plan_cost)
            moves = planner.plan(actual[0].arr, max_expansions=limit)
            self._stats.expansions = planner.expansions
            if moves is not None:
                return moves, actual[0], True
            self._stats.blocker_resets += 1
        self._blockers_on = False
        try:
            for a in actual:
                before = planner.expansions
                moves = planner.plan(a.arr)
                self._stats.expansions = planner.expansions
                if not self._plan_cost:
                    self._plan_cost = planner.expansions - before
                if moves is not None:
                    return moves, a, False
        finally:
            self._blockers_on = True
        return None, n, False

    def _grow(self, start: _Node, moves: list[tuple[int, int]]) -> Generator[Event, None, _Node]:
        """Make a task plan into a branch of the tree below `start` (each move weighed); its leaf."""
        leaf = start
        for o, to in moves:
            if leaf.status == NodeStatus.OPEN:
                leaf.status = NodeStatus.EXPANDED
            yield Expanded(leaf.snapshot(), self._t())
            c = self._new(leaf, apply(leaf.arr, [(o, to)]), o, NodeStatus.OPEN)
            if self.spite is not None:
                event, _ = self._weigh_lazily(c)
                yield event
            else:
                yield Weighted(c.snapshot(), 1.0, None, None, self._t())
            leaf = c
        return leaf

    def _shorten_validated(self, leaf: _Node) -> Generator[Event, None, Solved | Failed]:
        """The plan-shortening pass on a validated plan ("buffers", "staged").

        The plan is first re-checked exactly (so a verified plan is in hand). Then a shorter plan
        is sought at the task level, avoiding the moves learned to fail (`_shorter`: shortcuts by
        staged.improve, then the optimum under the reachability tables by staged.optimum where it
        is within reach). The shorter plan is made into a branch from the last validated
        node it shares and validated like any candidate plan: kept only if every action has
        motions and the whole plan passes the same exact re-check. Repeated while that gives
        shorter plans, at most SHORTEN_ROUNDS candidates, and only while the budget leaves time
        for the re-check (estimated from the first one's). A plan the optimum matches ends it."""
        t0 = time.perf_counter()
        best, result = leaf, self._solved(leaf)
        if isinstance(result, Failed):
            return result
        check_s = (time.perf_counter() - t0) / max(1, leaf.depth)  # the exact re-check's seconds per action
        self._stats.first_plan_s, self._stats.first_plan_length = self._t(), leaf.depth
        left = OPTIMUM_WORK
        for _ in range(SHORTEN_ROUNDS):
            branch = self._branch(best)
            moves = [(c.moved, c.to_p) for c in branch[1:]]
            try:
                new, left = self._shorter(branch[0].arr, moves, left,  # type: ignore[arg-type]
                                          reserve=2.0 * check_s * len(moves))
            except BudgetExceeded:
                break
            if len(new) >= len(moves):
                break
            k = next((i for i, (m, x) in enumerate(zip(new, moves)) if m != x), len(new))
            if self.spite is not None:
                new = new[:k] + rebuffer(self.task, branch[k].arr, new[k:], self._buffer_score, self._allowed)
            try:
                cand = yield from self._grow(branch[k], new[k:])
                ok = yield from self._validate(cand, candidate=True, replaces=len(moves))
            except BudgetExceeded:
                break
            if not ok:
                continue
            if self._deadline - time.perf_counter() < 2.0 * check_s * len(new):
                break  # no time left to re-check it: keep the verified plan
            shorter = self._solved(cand)
            if isinstance(shorter, Solved):
                self._stats.shortened += len(moves) - len(new)
                best = cand
        return self._solved(best, verified=True)

    def _shorter(self, start: Arrangement, moves: list[tuple[int, int]], left: int, reserve: float
                 ) -> tuple[list[tuple[int, int]], int]:
        """A plan shorter than `moves` at the task level, or `moves` if none is found; and the optimum
        search's work left (of OPTIMUM_WORK). First staged.improve's shortcuts, then the optimum (which
        also proves a plan shortest: `Stats.task_optimum`, if no move has been learned to fail). The
        shortcuts and the optimum stop (BudgetExceeded) once less than `reserve` seconds are left, the time a
        shorter plan's exact re-check would need."""

        def check() -> None:
            if time.perf_counter() > self._deadline - reserve:
                raise BudgetExceeded("no time left to re-check a shorter plan")

        new, spent = improve(self.task, start, moves, self._allowed, check=check)
        self._stats.expansions += spent
        if left <= 0:
            return new, left
        try:
            opt = optimum(self.task, start, 1 << 30, self._allowed, check, max_work=min(left, OPTIMUM_PROBE))
            work = opt.work
            self._stats.expansions += opt.expansions
            if opt.moves is None and not opt.impossible:
                if len(new) - opt.bound > OPTIMUM_GAP or left <= work:
                    return new, 0  # out of A*'s reach here: not tried again in later rounds
                opt = optimum(self.task, start, 1 << 30, self._allowed, check, max_work=left - work)  # further
                work += opt.work
                self._stats.expansions += opt.expansions
        except BudgetExceeded:
            return new, 0  # the shortcut plan may still fit in the time left
        left = max(0, left - work)
        if opt.moves is None:
            return new, left
        if not self._move_fails:
            self._stats.task_optimum = len(opt.moves)
        return (opt.moves if len(opt.moves) < len(new) else new), left

    def _allowed(self, o: int, frm: int, to: int, occ: int) -> bool:
        """Not a move known to fail its motions among these objects (the staged planner's filter)."""
        if self._known_to_fail(o, frm, to, occ):
            self._stats.learned_prunes += 1
            return False
        return True

    def _forbidden(self, o: int, frm: int, occ: int, targets: int) -> int:
        """The targets (a bitmask, among `targets`) _allowed would refuse for o leaving `frm` among `occ`,
        counted as learned prunes as _allowed counts them: one lookup per object instead of per target."""
        if self._known_to_fail(o, frm, -1, occ):
            out = targets
        else:
            out = 0
            for to in self._learned_to.get((o, frm), ()):
                if (targets >> to) & 1 and self._known_to_fail(o, frm, to, occ):
                    out |= 1 << to
        self._stats.learned_prunes += out.bit_count()
        return out

    def _buffer_score(self, arr: Arrangement, o: int, to: int) -> float:
        """sLRS's preference among buffers: SPITE's likelihood that the move's transfer is free."""
        assert self.spite is not None  # only sLRS rebuffers
        if self._fixed is None:
            self._fixed = FixedPathEstimator(self.ws, self.spite, self.reach)
        return float(self._fixed.estimate(arr, o, to).likelihood)

    def _estimate(self, qi: int, arr: Arrangement) -> float:
        """Queue qi's estimate of the actions left from arr: 0 the admissible bound, 1 the blocking estimate."""
        memo = self._h_memo[qi]
        h = memo.get(arr)
        if h is None:
            h = memo[arr] = float(self.task.lower_bound(arr) if qi == 0 else self.task.blocking_estimate(arr))
        return h

    def _weigh_lazily(self, n: _Node, qi: int = 0) -> tuple[Weighted, tuple[float, int, float]]:
        """sLRS's weight for a queued move the search has just taken out; its event and queue key."""
        assert n.parent is not None and n.moved is not None and n.to_p is not None  # a move, not the root
        assert self.spite is not None  # only sLRS weighs
        p = self.nodes[n.parent]
        if self._fixed is None:
            self._fixed = FixedPathEstimator(self.ws, self.spite, self.reach)
        est = self._fixed.estimate(p.arr, n.moved, n.to_p)
        n.weight, n.prefer = est.weight, est.grasps
        return Weighted(n.snapshot(), n.weight, est.likelihood, est.nodes, self._t()), self._key(n, qi)[:3]

    def _expand_buffers(self, n: _Node) -> Iterator[Event]:
        """Queue a move for every object: to its goal and to every free placement reachability allows.
        A blocked move to a goal counts as a reachability prune (no tree node: there are many)."""
        if n.status == NodeStatus.OPEN:
            n.status = NodeStatus.EXPANDED
        self._stats.expansions += 1
        yield Expanded(n.snapshot(), self._t())
        goal, task = self.problem.goal, self.task
        occ_all = task.occupancy(n.arr)
        depth = n.depth + 1
        for o in range(self.problem.n):
            occ = occ_all & ~(1 << n.arr[o])
            pickable = task.can_pick(n.arr[o], occ)
            for to in range(task.P):
                if to == n.arr[o] or ((occ >> to) & 1 and to != goal[o]):
                    continue
                if not (pickable and task.can_place(to, occ)):
                    self._stats.reachability_prunes += to == goal[o]
                    continue
                if self._known_to_fail(o, n.arr[o], to, occ):
                    self._stats.learned_prunes += 1
                    continue
                arr = tuple(to if j == o else p for j, p in enumerate(n.arr))
                seen = self._queued_depth.get(arr)
                if seen is not None and seen[0] <= depth and self.nodes[seen[1]].status not in _PRUNED:
                    continue
                self._queued_depth[arr] = (depth, n.id)
                self._queue_move(n, o, to, arr, depth)

    def _known_to_fail(self, o: int, frm: int, to: int, occ: int) -> bool:
        """Did moving o from `frm` to `to` (or picking o at `frm` at all) fail its motions among a subset
        of the placements in `occ`? (More objects only remove free grasps and roadmap edges, so it would
        fail again.) Or is one of the placements found in the way of such a failure still occupied?"""
        clear = self._must_clear
        if clear and self._blockers_on and (clear.get((o, frm, to), 0) | clear.get((o, frm, -1), 0)) & occ:
            return True
        fails = self._move_fails
        return any(m & occ == m for key in ((o, frm, to), (o, frm, -1)) for m in fails.get(key, ()))

    def _clear_first(self, o: int, frm: int, to: int) -> int:
        """Placements that must be empty before o may leave `frm` (for `to`; -1: for any target)."""
        clear = self._must_clear
        if not clear or not self._blockers_on:
            return 0
        return clear.get((o, frm, -1), 0) | (clear.get((o, frm, to), 0) if to >= 0 else 0)

    def _learn_failure(self, p: _Node, c: _Node, stage: MotionStage) -> tuple[int, ...]:
        """Remember c's failed move, and let the arrangements of its pruned subtree be reached another way.
        A failed transit (no pick grasp of the object reachable) fails whatever the target: it is
        remembered for every target (-1). With a SPITE, the objects in the way of the failed motion are
        named (slrs.rearrange.blockers) and the move waits until their placements are all empty; they
        are returned (object indices)."""
        assert c.moved is not None and c.to_p is not None
        o, frm = c.moved, p.arr[c.moved]
        occ = self.task.occupancy(p.arr) & ~(1 << frm)
        to = -1 if stage in (MotionStage.TRANSIT, MotionStage.NO_PICK_GRASP) else c.to_p
        self._move_fails.setdefault((o, frm, to), []).append(occ)
        if to >= 0:
            self._learned_to.setdefault((o, frm), set()).add(to)
        finder = self._blocker_finder
        sp = self.spite if self.spite is not None else self._guide
        if finder is None and sp is not None and self.strategy == Strategy.STAGED:
            finder = self._blocker_finder = BlockerFinder(self.ws, self.problem, self.reach, sp, self.validator)
        if finder is None or stage not in (MotionStage.TRANSIT, MotionStage.TRANSFER):
            return ()
        assert p.robot is not None  # failures happen validating from an actual node
        found = finder.transit(p.arr, p.robot, o) if stage == MotionStage.TRANSIT else finder.transfer(p.arr, o, to)
        found &= occ
        if not found:
            return ()
        self._stats.learned_blockers += 1
        self._must_clear[(o, frm, to)] = self._must_clear.get((o, frm, to), 0) | found
        return tuple(j for j, q in enumerate(p.arr) if j != o and (found >> q) & 1)

    def _queue_move(self, n: _Node, o: int, to: int, arr: Arrangement, depth: int) -> None:
        """Queue the move in both queues, with the parent's estimates (one action less if it reaches
        the goal, one more if it leaves it); each is evaluated when a queue first takes the move out."""
        step = (to == self.problem.goal[o]) - (n.arr[o] == self.problem.goal[o])
        self._seq += 1
        for qi, heap in enumerate((self._heap, self._heap2)):
            h = self._h_memo[qi].get(arr)
            known = h is not None
            est = h if h is not None else max(0.0, self._estimate(qi, n.arr) - step)
            heapq.heappush(heap, (depth + HEURISTIC_WEIGHT * est, -depth, 1.0, self._seq, n.id, o, to, arr, known))

    def _buffers_child(self, n: _Node, o: int, arr: Arrangement) -> Iterator[Event]:
        """A move skipped as a duplicate of a now motion-pruned node gets queued again."""
        self._queued_depth.pop(arr, None)
        self._queue_move(n, o, arr[o], arr, n.depth + 1)
        return iter(())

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
            self._skipped.setdefault(arr, []).append((n.id, o, self.problem.goal[o]))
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
        weight, likelihood, path, prefer = self._weigh(n, o, self.problem.goal[o])
        c.weight, c.prefer = weight, prefer
        if likelihood == 0.0 and self._spite_knows_it_fails(n, o, self.problem.goal[o]):
            c.status = NodeStatus.SPITE_PRUNED
            self._stats.spite_prunes += 1
            yield ActionFailed(c.snapshot(), KNOWN_TO_FAIL, (c.id,), self._t(), known=True)
            return
        self._push(c)
        yield Weighted(c.snapshot(), weight, likelihood, path, self._t())

    def _spite_knows_it_fails(self, n: _Node, o: int, to: int) -> bool:
        """sLRS's semi-lazy prune: SPITE's exact results so far already show the move from n has no motion
        (weighting.known_to_fail), so it is pruned now rather than in a candidate plan's validation."""
        assert self.spite is not None  # a likelihood comes only from SPITE
        return known_to_fail(self.ws, self.spite, self.problem.names, n.arr, o, to, n.robot if n.actual else None,
                             self.reach, self.problem.shapes)

    def _weigh(self, n: _Node, o: int, to: int, pairs: int | None = None
               ) -> tuple[float, float | None, tuple[int, ...] | None, tuple[int, int] | None]:
        """(weight, likelihood, SPITE path, preferred grasp pair) of moving o to `to` from node n.
        The one place LRS and sLRS differ."""
        if self.spite is None:
            return 1.0, None, None, None
        pairs = self.weigh_pairs if pairs is None else pairs
        if self.reach.mode == "grasp":
            est = action_estimate(self.ws, self.spite, self.problem.names, n.arr, o, to, self._robot_at(n),
                                  self.reach, pairs, self.problem.shapes)
        else:
            est = transfer_estimate(self.ws, self.spite, self.problem.names, n.arr, o, to, self.reach, pairs,
                                    self.problem.shapes)
        return est.weight, est.likelihood, est.nodes, est.grasps

    def _robot_at(self, n: _Node) -> int:
        """The arm's roadmap node after n's action: known if validated, else where its preferred place
        grasp leaves it (its pre-grasp), else home."""
        if n.robot is not None:
            return n.robot
        if n.prefer is not None:
            return int(self.ws.roadmap.pregrasp_node[n.prefer[1]])
        return int(self.ws.roadmap.home_node)

    # -- motion validation -----------------------------------------------------------------

    def _branch(self, n: _Node) -> list[_Node]:
        out = [n]
        while out[-1].parent is not None:
            out.append(self.nodes[out[-1].parent])
        return out[::-1]

    def _validate(self, n: _Node, candidate: bool, replaces: int | None = None) -> Generator[Event, None, bool]:
        """Validate the branch to n from its nearest actual ancestor. True if every action has motions.
        `replaces`: the length of the validated plan a shorter candidate would replace."""
        branch = self._branch(n)
        if candidate:
            self._stats.candidates += 1
            n.status = NodeStatus.CANDIDATE
            yield CandidatePlan(tuple(b.id for b in branch), self._t(), replaces)
        for c in branch:
            if c.actual:
                continue
            assert c.parent is not None and c.moved is not None and c.to_p is not None  # not the root
            p = self.nodes[c.parent]
            assert p.robot is not None  # the branch is validated from the root down, so p is actual
            res = self.motion.move(p.arr, p.robot, c.moved, c.to_p, self._deadline, c.prefer)
            if isinstance(res, MotionFailure):
                pruned = self._motion_prune(c)
                self._stats.search_limit_prunes += res.search_limited
                blockers: tuple[int, ...] = ()
                if self.strategy in (Strategy.BUFFERS, Strategy.STAGED):
                    blockers = self._learn_failure(p, c, res.stage)
                    for i in pruned:
                        self._queued_depth.pop(self.nodes[i].arr, None)
                yield ActionFailed(c.snapshot(), res.reason, tuple(pruned), self._t(), blockers)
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
            if k.status not in (NodeStatus.REACH_PRUNED, NodeStatus.SPITE_PRUNED):  # leaves keep their own reason
                k.status, k.queued = NodeStatus.MOTION_PRUNED, False
                if self._alive.get(k.arr) == k.id:
                    del self._alive[k.arr]
            out.append(k.id)
            stack.extend(k.children)
        return out

    def _revive(self, arr: Arrangement) -> Iterator[Event]:
        """Children skipped as duplicates of a now-pruned arrangement get their chance."""
        for pid, o, _to in self._skipped.pop(arr, []):
            p = self.nodes[pid]
            if p.status not in _PRUNED and arr not in self._alive:
                if self.strategy == Strategy.BUFFERS:
                    yield from self._buffers_child(p, o, arr)
                else:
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
        if self._guide is not None:
            tries = self._guided_moves(n.arr)
            o = tries[0][0] if tries else next(j for j, p in enumerate(n.arr) if p != self.problem.goal[j])
        else:
            o = self._perturbed_object(n.arr)
            tries = [(o, b) for b in self._buffers(n.arr, o)]
        reason = PerturbationFailure.NO_MOTION if tries else PerturbationFailure.NO_BUFFER
        for o, b in tries:
            arr = tuple(b if j == o else p for j, p in enumerate(n.arr))
            if arr in self._alive:
                continue
            assert n.robot is not None  # n is actual
            if self.spite is not None and self._spite_knows_it_fails(n, o, b):
                self._stats.spite_prunes += 1  # a buffer move SPITE knows has no motion: not validated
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
        blocking: set[int] = set()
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

    def _pending_grasps(self, arr: Arrangement, skip: int) -> list[np.ndarray]:
        """Grasp rows of what is still pending for the objects not at their goal (except `skip`):
        their pick grasps where they stand and their place grasps at their goals."""
        goal, g = self.problem.goal, self.ws.grasps
        out = []
        for i in range(self.problem.n):
            if i != skip and arr[i] != goal[i]:
                out.append(self.reach.pick_table[g.of_placement(arr[i])])
                out.append(self.reach.place_table[g.of_placement(goal[i])])
        return out

    def _guided_moves(self, arr: Arrangement) -> list[tuple[int, int]]:
        """The "spite" strategy's perturbation: up to two (object, buffer) moves to new arrangements.

        The object is the one (among those that can be picked now) whose removal frees the most
        of what is pending: the pending grasps its placement blocks or occupies (reachability
        tables) plus the share of each pending action's SPITE transfer path it makes unknown.
        Its buffers are the free placements it can reach that block the fewest pending grasps
        and goals, ties broken by the highest SPITE likelihood for the move. If every such move
        leads to an arrangement already in the tree, the next object in the ranking is tried.
        """
        sp, names, goal = self._guide, self.problem.names, self.problem.goal
        assert sp is not None  # the "spite" strategy has its SPITE
        movable = [o for o in range(self.problem.n) if arr[o] != goal[o]
                   and len(self.reach.object_grasps(o, arr[o], arr))]
        if not movable:
            return []
        paths = {i: transfer_estimate(self.ws, sp, names, arr, i, goal[i], self.reach, 2).edges or ()
                 for i in range(self.problem.n) if arr[i] != goal[i]}
        arrange_spite(self.ws, sp, names, arr)
        pending_goal = {goal[i]: i for i in paths}
        score = {}
        for c in movable:
            arm, held = sp.blocked(names[c])
            blocks = set(arm.tolist()) | set(held.tolist())
            s = float(sum(int(t[:, arr[c]].sum()) for t in self._pending_grasps(arr, c)))
            owner = pending_goal.get(arr[c])
            if owner is not None and owner != c:
                s += len(self.ws.grasps.of_placement(arr[c]))  # it stands on a pending goal
            s += sum(len(blocks.intersection(e)) / len(e) for i, e in paths.items() if i != c and e)
            score[c] = s
        out: list[tuple[int, int]] = []
        for c in sorted(movable, key=lambda c: (-score[c], c)):
            for b in self._guided_buffers(arr, c):
                if tuple(b if j == c else p for j, p in enumerate(arr)) not in self._alive:
                    out.append((c, b))
            if len(out) >= 2:
                break
        return out[:2]

    def _guided_buffers(self, arr: Arrangement, o: int) -> list[int]:
        """Free placements o can reach, blocking the fewest pending grasps and goals; among the four
        best, ordered by that count and then by SPITE's likelihood for the move."""
        goal = self.problem.goal
        pending_goals = {goal[i] for i in range(self.problem.n) if i != o and arr[i] != goal[i]}
        tables = self._pending_grasps(arr, o)
        free = [b for b in range(len(self.ws.scene.placements))
                if b not in arr and b != goal[o] and self.reach.movable(o, arr, b)]
        blocks = {b: sum(int(t[:, b].sum()) for t in tables) + 2 * (b in pending_goals) for b in free}
        top = sorted(free, key=lambda b: (blocks[b], b))[:4]
        assert self._guide is not None  # the "spite" strategy has its SPITE
        lik = {b: transfer_estimate(self.ws, self._guide, self.problem.names, arr, o, b, self.reach, 2).likelihood
               for b in top}
        return [int(b) for b in sorted(top, key=lambda b: (blocks[b], -lik[b], b))]

    # -- the end ----------------------------------------------------------------------------

    def _solved(self, leaf: _Node, verified: bool = False) -> Solved | Failed:
        """The validated plan ending at leaf, re-checked exactly (`verified`: it already passed that check)."""
        branch = self._branch(leaf)[1:]
        actions = [b.action for b in branch if b.action is not None]
        assert len(actions) == len(branch), "every node of a validated branch has its action"
        errors = [] if verified else verify_actions(self.ws, self.problem, actions)
        if errors:
            return self._failed("the plan failed the final continuous-time check: " + "; ".join(errors[:3]),
                                FailureKind.FINAL_CHECK)
        goal = self.problem.goal
        s = replace(self.stats(), solved=True, plan_length=len(actions),
                    buffer_moves=sum(a.to_p != goal[a.obj] for a in actions))
        return Solved(Plan(self.problem, self.algorithm, actions, [b.id for b in branch]), s, s.total_s)
