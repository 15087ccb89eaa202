"""What the solver reports: the typed events of its stream, tree-node snapshots, statistics and plans.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from enum import StrEnum

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.motion import ActionMotions
from slrs.rearrange.problem import Problem
from slrs.rearrange.registry import Algorithm


class NodeStatus(StrEnum):
    """A search-tree node's status (the values the workbench colours and plans record)."""

    OPEN = "open"  # created, not expanded yet
    EXPANDED = "expanded"
    REACH_PRUNED = "reachability-pruned"  # its action breaks a reachability constraint
    MOTION_PRUNED = "motion-pruned"  # its action, or one above it, has no collision-free motion
    SPITE_PRUNED = "spite-pruned"  # sLRS: SPITE's exact results already show its action has no motion (not validated)
    CANDIDATE = "candidate"  # the goal leaf of a candidate plan
    VALIDATED = "validated"  # its action has validated motions
    PERTURBATION = "perturbation"  # an object moved to a buffer (validated on creation)


class FailureKind(StrEnum):
    """Why the solver ended without a plan."""

    BUDGET = "budget"  # the time budget ran out
    EXHAUSTED = "exhausted"  # nothing left to expand after the perturbation limit
    FINAL_CHECK = "final-check"  # the plan failed the final continuous-time re-check


class PerturbationFailure(StrEnum):
    """Why a perturbation moved nothing."""

    NO_BUFFER = "no reachable free buffer placement"
    NO_MOTION = "no motion to either buffer"


NO_PLAN = "no plan within budget"  # Failed.reason when the budget ran out


@dataclass(frozen=True)
class TreeNode:
    """A snapshot of one search-tree node. `moved`/`from_p`/`to_p` describe the action into it."""

    id: int
    parent: int | None
    arrangement: Arrangement
    moved: int | None
    from_p: int | None
    to_p: int | None
    depth: int
    status: NodeStatus
    weight: float


@dataclass
class Stats:
    """Per-run statistics (the paper's Table I metrics and more)."""

    algorithm: Algorithm
    solved: bool = False
    reachability_prunes: int = 0
    motion_prunes: int = 0
    search_limit_prunes: int = 0  # of the motion prunes: a roadmap search stopped at its limit (LRS), not a proof
    learned_prunes: int = 0  # "buffers": moves skipped because the same move failed among fewer objects
    spite_prunes: int = 0  # sLRS: moves (tree children, perturbation tries) SPITE knows have no motion, not validated
    learned_blockers: int = 0  # failed motions whose blockers were named (a move waits until they are all gone)
    learned_hard: int = 0  # placements named 3 times in the way of one move: it fails while they are occupied
    blocker_resets: int = 0  # "staged": re-plans that found no plan clearing them and planned without them
    plan_repairs: int = 0  # "staged": plans mended around a failed move (slrs.rearrange.repair) instead of re-planned
    perturbations: int = 0
    motion_validations: int = 0  # exact edge checks
    action_validations: int = 0  # actions (pick-and-place moves) sent to the motion layer
    roadmap_queries: int = 0
    expansions: int = 0
    candidates: int = 0
    nodes: int = 0
    plan_length: int = 0
    buffer_moves: int = 0  # actions of the plan that put an object somewhere other than its goal
    shortened: int = 0  # actions the plan-shortening pass removed from the validated plan (re-validated)
    first_plan_length: int = 0  # "buffers", "staged": the first validated plan, before the shortening pass
    first_plan_s: float = 0.0  # when it was validated (the shortening pass then runs within the budget)
    objects_to_move: int = 0  # objects not at their goal at the start (each needs an action)
    lower_bound: int = 0  # admissible bound on the plan length under the run's reachability constraints
    task_optimum: int = 0  # "buffers", "staged": the shortest plan under those constraints (A*), 0 if not proven
    strategy: str = "random"
    reachability: str = "approach"
    search_s: float = 0.0
    motion_s: float = 0.0
    total_s: float = 0.0
    reason: str = ""
    # Motion post-processing (slrs.rearrange.postprocess), after the search and not in total_s: whether the
    # reported motions are post-processed, its seconds and straight segments checked in continuous time, and the
    # plan's joint-space motion length (rad) raw, after shortcutting and as reported.
    postprocessed: bool = False
    postprocess_s: float = 0.0
    postprocess_checks: int = 0
    raw_motion_length: float = 0.0
    shortcut_motion_length: float = 0.0
    motion_length: float = 0.0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Expanded:
    node: TreeNode
    t: float


@dataclass(frozen=True)
class ReachabilityPruned:
    node: TreeNode
    reason: str
    t: float


@dataclass(frozen=True)
class Weighted:
    """The weight given to an open node; `path` is SPITE's best transfer path (sLRS) or None (LRS)."""

    node: TreeNode
    weight: float
    likelihood: float | None
    path: tuple[int, ...] | None
    t: float


@dataclass(frozen=True)
class CandidatePlan:
    nodes: tuple[int, ...]  # ids from the root to the goal leaf
    t: float
    replaces: int | None = None  # a shortening of the validated plan of this many actions (None: a first plan)


@dataclass(frozen=True)
class ActionValidated:
    node: TreeNode
    action: ActionMotions
    t: float


@dataclass(frozen=True)
class ActionFailed:
    node: TreeNode
    reason: str
    pruned: tuple[int, ...]  # the node and its subtree, now motion-pruned
    t: float
    # objects found in the way of the failed motion ("buffers", "staged" with SPITE; slrs.rearrange.blockers):
    # the re-plan clears them all before trying this move again
    blockers: tuple[int, ...] = ()
    # sLRS pruned it when it was generated: SPITE's remembered exact results already show it has no motion,
    # so it was never motion-validated (counted in Stats.spite_prunes, not motion_prunes)
    known: bool = False


@dataclass(frozen=True)
class Perturbation:
    """An object moved to a buffer from tree node `source`; `node` is None if no buffer could be reached."""

    source: int
    obj: int
    node: TreeNode | None
    buffer: int | None
    reason: PerturbationFailure | str  # "" when an object was moved
    t: float


@dataclass
class Plan:
    """A validated, re-checked plan: the actions in order."""

    problem: Problem
    algorithm: Algorithm
    actions: list[ActionMotions]
    node_ids: list[int]


@dataclass(frozen=True)
class Solved:
    plan: Plan
    stats: Stats
    t: float


@dataclass(frozen=True)
class Failed:
    reason: str
    stats: Stats
    t: float
    kind: FailureKind | None = None  # None: ended outside the search (a bad problem, a failed replay)


Event = (Expanded | ReachabilityPruned | Weighted | CandidatePlan | ActionValidated | ActionFailed
         | Perturbation | Solved | Failed)


