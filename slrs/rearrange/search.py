"""The search core every strategy shares: the tree, its queue and statistics, time, weighing and the end.

`SearchCore` holds one query's state: the tree of `SearchNode`s (arrangements reached by actions),
the open queue, the arrangements alive in the tree and the moves skipped as their duplicates, the
statistics, the time and expansion budgets, the motion layer and the failure memory. A strategy
(`SearchStrategy`, one module each in slrs.rearrange.strategies, listed in slrs.rearrange.registry)
decides which nodes are made and in what order; candidate plans are validated by
slrs.rearrange.validation and shortened by slrs.rearrange.shortening.

LRS and sLRS differ only in `weigh` (and in the path finder of the motion layer): LRS weighs every
action 1, sLRS by SPITE's estimate of its transfer path (or, with the "grasp" tables, of the whole action).
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Generator, Iterator
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.events import (
    Event,
    Expanded,
    Failed,
    FailureKind,
    NodeStatus,
    Plan,
    Solved,
    Stats,
    TreeNode,
    Weighted,
)
from slrs.rearrange.learning import FailureMemory
from slrs.rearrange.motion import (
    ActionMotions,
    BudgetExceeded,
    LazyRoadmap,
    MotionLayer,
    PathFinder,
    SpitePaths,
    verify_actions,
)
from slrs.rearrange.problem import Problem
from slrs.rearrange.registry import Algorithm
from slrs.rearrange.taskmodel import TaskModel
from slrs.rearrange.taskplans import apply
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

PRUNED = (NodeStatus.MOTION_PRUNED, NodeStatus.REACH_PRUNED, NodeStatus.SPITE_PRUNED)


@dataclass
class SearchNode:
    """A node of the search tree: an arrangement and the action (`moved` from `from_p` to `to_p`) into it."""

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


class SearchStrategy:
    """How a query searches: which nodes it makes, in what order, and what it does without open nodes.

    The core calls these hooks; the defaults are those of LRS's tree search. A strategy is made once
    per query, with its core and the SPITE the caller gave (None for LRS unless the strategy needs one).
    """

    learns_failures: ClassVar[bool] = False  # remember failed moves in the core's FailureMemory
    names_blockers: ClassVar[bool] = False  # ... and, with a SPITE, name the objects in their way

    def __init__(self, core: SearchCore, spite: Spite | None) -> None:
        self.core = core

    def search(self, root: SearchNode) -> Generator[Event, None, Solved | Failed]:
        """The events of the search from the root; returns the final one."""
        raise NotImplementedError

    def key(self, n: SearchNode, queue: int = 0) -> tuple:
        """n's entry in the open queue `queue` (smallest first): deepest first, then lowest weight."""
        return (-n.depth, n.weight, n.id)

    def revive(self, parent: SearchNode, o: int, arr: Arrangement) -> Iterator[Event]:
        """Make again the move of o from `parent` to `arr`, skipped as a duplicate of a node now pruned."""
        return iter(())

    def pruned(self, ids: list[int]) -> None:
        """These nodes have just been motion-pruned (a hook for the strategy's own bookkeeping)."""


class SearchCore:
    """One query's search state, shared by its strategy, validation and shortening."""

    def __init__(self, ws: Workspace, problem: Problem, algorithm: Algorithm, strategy: str,
                 strategy_class: type[SearchStrategy], spite: Spite | None, mode: str, budget_s: float, seed: int,
                 max_perturbations: int, max_expansions: int | None) -> None:
        self.ws, self.problem, self.algorithm = ws, problem, algorithm
        self.budget_s, self.seed, self.max_perturbations = budget_s, seed, max_perturbations
        self.max_expansions = max_expansions
        self.weigh_pairs = MAX_PAIRS  # sLRS: (pick, place) grasp pairs whose transfer paths SPITE estimates per action
        self.reach = Reachability(ws.grasps, problem.goal, problem.shapes, mode)
        self.task = TaskModel(self.reach)
        self.validator = EdgeValidator(ws)  # counts every exact edge check of this query
        self.spite = spite if algorithm.info.needs_spite else None  # the SPITE sLRS weighs with
        finder: PathFinder
        if self.spite is not None:
            finder = SpitePaths(ws, problem, self.spite, self.validator)
        else:
            finder = LazyRoadmap(ws, self.validator, problem=problem)
        self.motion = MotionLayer(ws, problem, self.reach, finder, self.validator, commit_pick=mode == "grasp")
        start = tuple(problem.start)
        self.stats = Stats(algorithm, strategy=strategy, reachability=mode,
                           objects_to_move=sum(a != b for a, b in zip(problem.start, problem.goal)),
                           lower_bound=self.task.lower_bound(start))  # the search's own counts
        self.memory = FailureMemory(ws, problem, self.reach, self.task, self.stats, self.spite, self.validator)
        self.nodes: dict[int, SearchNode] = {}
        self.heap: list[tuple] = []
        self.alive: dict[Arrangement, int] = {}
        self.skipped: dict[Arrangement, list[tuple[int, int, int]]] = {}  # arr -> (parent, object, target)
        self.rng = np.random.default_rng(seed)
        self.fixed: FixedPathEstimator | None = None  # the cheap per-move weights of searches that weigh many
        self.t0 = 0.0
        self.deadline = 0.0
        self.paused: float | None = None  # when the caller took the current event
        self.started = False
        self.strategy = strategy_class(self, spite)

    # -- time and statistics -----------------------------------------------------------------

    def start(self) -> None:
        """Start the clock (once per query)."""
        self.started = True
        self.t0 = time.perf_counter()
        self.deadline = self.t0 + self.budget_s

    def pause(self) -> None:
        """The caller took an event: its time until `resume` does not count."""
        self.paused = time.perf_counter()

    def resume(self) -> None:
        assert self.paused is not None
        away = time.perf_counter() - self.paused
        self.paused = None
        self.t0 += away
        self.deadline += away

    def t(self) -> float:
        """Seconds of the solver's own work so far."""
        now = time.perf_counter() if self.paused is None else self.paused
        return now - self.t0

    def check_time(self, expansions: int = 0) -> None:
        """End the search (BudgetExceeded) once its time or its expansion budget is spent; `expansions`
        is a running count the statistics do not hold yet (the staged planner's A* while it plans)."""
        if time.perf_counter() > self.deadline:
            raise BudgetExceeded("time budget exhausted during the search")
        if self.max_expansions is not None and max(expansions, self.stats.expansions) > self.max_expansions:
            raise BudgetExceeded("expansion budget exhausted during the search")

    def snapshot_stats(self) -> Stats:
        """The statistics so far, with the motion layer's counts (a copy)."""
        motion = self.motion
        total = self.t() if self.started else 0.0
        return replace(self.stats, motion_validations=self.validator.checks, action_validations=motion.actions,
                       roadmap_queries=motion.finder.searches, motion_s=motion.seconds, total_s=total,
                       search_s=max(0.0, total - motion.seconds), nodes=len(self.nodes))

    def failed(self, reason: str, kind: FailureKind) -> Failed:
        s = replace(self.snapshot_stats(), solved=False, reason=reason)
        return Failed(reason, s, s.total_s, kind)

    # -- the tree ----------------------------------------------------------------------------

    def root(self) -> SearchNode:
        """The root: the start arrangement, the arm at home."""
        root = self.new(None, tuple(self.problem.start), None, NodeStatus.OPEN)
        root.actual, root.robot = True, int(self.ws.roadmap.home_node)
        return root

    def new(self, parent: SearchNode | None, arr: Arrangement, moved: int | None, status: NodeStatus) -> SearchNode:
        n = SearchNode(len(self.nodes), None if parent is None else parent.id, arr, moved,
                       None if parent is None or moved is None else parent.arr[moved],
                       None if moved is None else arr[moved], 0 if parent is None else parent.depth + 1, status)
        self.nodes[n.id] = n
        if parent is not None:
            parent.children.append(n.id)
        return n

    def push(self, n: SearchNode) -> None:
        """Queue n (in the open queue, by the strategy's key); it is now the node of its arrangement."""
        n.queued = True
        self.alive[n.arr] = n.id
        heapq.heappush(self.heap, self.strategy.key(n))

    def branch(self, n: SearchNode) -> list[SearchNode]:
        """The nodes from the root to n."""
        out = [n]
        while out[-1].parent is not None:
            out.append(self.nodes[out[-1].parent])
        return out[::-1]

    def grow(self, start: SearchNode, moves: list[tuple[int, int]]) -> Generator[Event, None, SearchNode]:
        """Make a task plan into a branch of the tree below `start` (each move weighed); its leaf."""
        leaf = start
        for o, to in moves:
            if leaf.status == NodeStatus.OPEN:
                leaf.status = NodeStatus.EXPANDED
            yield Expanded(leaf.snapshot(), self.t())
            c = self.new(leaf, apply(leaf.arr, [(o, to)]), o, NodeStatus.OPEN)
            if self.spite is not None:
                event, _ = self.weigh_lazily(c)
                yield event
            else:
                yield Weighted(c.snapshot(), 1.0, None, None, self.t())
            leaf = c
        return leaf

    # -- weighing ----------------------------------------------------------------------------

    def weigh(self, n: SearchNode, o: int, to: int, pairs: int | None = None
              ) -> tuple[float, float | None, tuple[int, ...] | None, tuple[int, int] | None]:
        """(weight, likelihood, SPITE path, preferred grasp pair) of moving o to `to` from node n.
        The one place LRS and sLRS differ."""
        if self.spite is None:
            return 1.0, None, None, None
        pairs = self.weigh_pairs if pairs is None else pairs
        if self.reach.mode == "grasp":
            est = action_estimate(self.ws, self.spite, self.problem.names, n.arr, o, to, self.robot_at(n),
                                  self.reach, pairs, self.problem.shapes)
        else:
            est = transfer_estimate(self.ws, self.spite, self.problem.names, n.arr, o, to, self.reach, pairs,
                                    self.problem.shapes)
        return est.weight, est.likelihood, est.nodes, est.grasps

    def robot_at(self, n: SearchNode) -> int:
        """The arm's roadmap node after n's action: known if validated, else where its preferred place
        grasp leaves it (its pre-grasp), else home."""
        if n.robot is not None:
            return n.robot
        if n.prefer is not None:
            return int(self.ws.roadmap.pregrasp_node[n.prefer[1]])
        return int(self.ws.roadmap.home_node)

    def spite_knows_it_fails(self, n: SearchNode, o: int, to: int) -> bool:
        """sLRS's semi-lazy prune: SPITE's exact results so far already show the move from n has no motion
        (weighting.known_to_fail), so it is pruned now rather than in a candidate plan's validation."""
        assert self.spite is not None  # a likelihood comes only from SPITE
        return known_to_fail(self.ws, self.spite, self.problem.names, n.arr, o, to, n.robot if n.actual else None,
                             self.reach, self.problem.shapes)

    def fixed_paths(self) -> FixedPathEstimator:
        """sLRS's cheap per-move weights (SPITE's labels of a cached object-free transfer path)."""
        assert self.spite is not None  # only sLRS weighs
        if self.fixed is None:
            self.fixed = FixedPathEstimator(self.ws, self.spite, self.reach)
        return self.fixed

    def weigh_lazily(self, n: SearchNode, queue: int = 0) -> tuple[Weighted, tuple]:
        """sLRS's weight for a queued move the search has just taken out; its event and queue key."""
        assert n.parent is not None and n.moved is not None and n.to_p is not None  # a move, not the root
        p = self.nodes[n.parent]
        est = self.fixed_paths().estimate(p.arr, n.moved, n.to_p)
        n.weight, n.prefer = est.weight, est.grasps
        return Weighted(n.snapshot(), n.weight, est.likelihood, est.nodes, self.t()), self.strategy.key(n, queue)[:3]

    def buffer_score(self, arr: Arrangement, o: int, to: int) -> float:
        """sLRS's preference among buffers: SPITE's likelihood that the move's transfer is free."""
        return float(self.fixed_paths().estimate(arr, o, to).likelihood)

    # -- the end -----------------------------------------------------------------------------

    def solved(self, leaf: SearchNode, verified: bool = False) -> Solved | Failed:
        """The validated plan ending at leaf, re-checked exactly (`verified`: it already passed that check)."""
        branch = self.branch(leaf)[1:]
        actions = [b.action for b in branch if b.action is not None]
        assert len(actions) == len(branch), "every node of a validated branch has its action"
        errors = [] if verified else verify_actions(self.ws, self.problem, actions)
        if errors:
            return self.failed("the plan failed the final continuous-time check: " + "; ".join(errors[:3]),
                               FailureKind.FINAL_CHECK)
        goal = self.problem.goal
        s = replace(self.snapshot_stats(), solved=True, plan_length=len(actions),
                    buffer_moves=sum(a.to_p != goal[a.obj] for a in actions))
        return Solved(Plan(self.problem, self.algorithm, actions, [b.id for b in branch]), s, s.total_s)
