"""The search as a timeline: every solver event is one step, with one sentence that explains it in the paper's
terms, the tree as it stood after it, the node whose arrangement the shelf shows and where the arm is.

`explain(event, ctx)` is a pure function (event -> sentence); `SearchTimeline` rebuilds the tree's state
after any step from the events alone (a node appears with the first event about it and changes status with
later ones), so scrubbing back never needs the solver again. Checkpoints every CHECKPOINT steps keep looking
up a step cheap on runs of thousands of events.
"""

from __future__ import annotations

from bisect import bisect_left, bisect_right
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from slrs import (
    STRATEGIES,
    ActionFailed,
    ActionValidated,
    CandidatePlan,
    Event,
    Expanded,
    Failed,
    Perturbation,
    Problem,
    ReachabilityPruned,
    Solved,
    Strategy,
    StrategyInfo,
    TreeNode,
    Weighted,
    resolve_strategy,
)
from slrs.drawing import CANDIDATE, MOTION_PRUNED, REACH_PRUNED, SPITE_PRUNED

CHECKPOINT = 256  # steps between stored copies of the tree's state
FADE_STEPS = 6  # a change stays highlighted for this many steps, fading


class StepKind(StrEnum):
    """What kind of step an event is (the timeline's tags; the values are what the panel shows)."""

    EXPAND = "expand"
    REACH_PRUNE = "reachability prune"
    WEIGH = "weigh"
    CANDIDATE = "candidate plan"
    VALIDATED = "motion validated"
    MOTION_PRUNE = "motion prune"
    PERTURB = "perturbation"
    SOLVED = "solved"
    FAILED = "failed"


class Landmark(StrEnum):
    """The steps a lecture jumps between: where the search shows what the paper is about (the values are what the
    panel shows)."""

    CANDIDATE = "candidate plan"
    FAILED = "failed validation"
    SPITE_PRUNE = "SPITE prune"
    PERTURB = "perturbation"
    SOLUTION = "solution"


LANDMARKS = tuple(Landmark)


def landmark_of(event: Event) -> Landmark | None:
    """Which landmark an event is, if any: a candidate plan, a motion validation that failed, a move sLRS prunes
    because SPITE's remembered results already show it has no motion, a perturbation (tried or failed), a solution."""
    if isinstance(event, CandidatePlan):
        return Landmark.CANDIDATE
    if isinstance(event, ActionFailed):
        return Landmark.SPITE_PRUNE if event.known else Landmark.FAILED
    if isinstance(event, Perturbation):
        return Landmark.PERTURB
    if isinstance(event, Solved):
        return Landmark.SOLUTION
    return None


@dataclass(frozen=True)
class ExplainContext:
    """What a sentence needs besides the event: names of objects and placements, the goal, the algorithm."""

    objects: tuple[str, ...]
    placements: tuple[str, ...]
    goal: tuple[int, ...]
    algorithm: str = "slrs"
    strategy: str = "random"

    @classmethod
    def of(cls, problem: Problem, algorithm: str, strategy: str = "random") -> ExplainContext:
        return cls(tuple(problem.names), tuple(problem.scene.placement_names()), tuple(problem.goal),
                   str(algorithm), str(strategy))

    def action(self, n: TreeNode) -> str:
        """'red r0c1 -> r2c4' for the action into node n ('the start' for the root)."""
        if n.moved is None or n.from_p is None or n.to_p is None:
            return "the start"
        buffer = "" if n.to_p == self.goal[n.moved] else " (a buffer, not its goal)"
        return f"{self.objects[n.moved]} {self.placements[n.from_p]} -> {self.placements[n.to_p]}{buffer}"

    def strategy_info(self) -> StrategyInfo:
        """What the registry says of the run's strategy (LRS's tree search for a name it does not list)."""
        return resolve_strategy(self.strategy).info if self.strategy in STRATEGIES else Strategy.RANDOM.info

    def off_goal(self, n: TreeNode) -> int:
        return sum(p != g for p, g in zip(n.arrangement, self.goal))


def kind_of(event: Event) -> StepKind:
    """The step kind of an event."""
    return {Expanded: StepKind.EXPAND, ReachabilityPruned: StepKind.REACH_PRUNE, Weighted: StepKind.WEIGH,
            CandidatePlan: StepKind.CANDIDATE, ActionValidated: StepKind.VALIDATED,
            ActionFailed: StepKind.MOTION_PRUNE, Perturbation: StepKind.PERTURB, Solved: StepKind.SOLVED,
            Failed: StepKind.FAILED}[type(event)]


def _plural(k: int, word: str) -> str:
    return f"{k} {word}" if k == 1 else f"{k} {word}s"


def explain(event: Event, ctx: ExplainContext) -> str:
    """One sentence saying what the solver did in this event and why, in the paper's terms."""
    alg = ctx.algorithm.upper().replace("SLRS", "sLRS")
    if isinstance(event, Expanded):
        n, k = event.node, ctx.off_goal(event.node)
        where = "the root (the start arrangement)" if n.moved is None else f"node #{n.id} (after {ctx.action(n)})"
        return ctx.strategy_info().expand_text.format(where=where, off=_plural(k, "object"))
    if isinstance(event, ReachabilityPruned):
        return f"pruned moving {ctx.action(event.node)}: {event.reason}"
    if isinstance(event, Weighted):
        what = f"moving {ctx.action(event.node)}"
        if event.likelihood is None:
            return f"{alg} queues {what} at depth {event.node.depth} with weight 1 (LRS does not weigh actions)"
        if event.likelihood <= 0.0:
            return (f"{alg} weighs {what}: no edge of its transfer path is known SPITE-valid, "
                    f"weight inf (tried after every better-known action)")
        return (f"{alg} weighs {what}: {event.likelihood:.0%} of its transfer path is SPITE-valid, "
                f"weight {event.weight:.2g}")
    if isinstance(event, CandidatePlan):
        k = len(event.nodes) - 1
        if event.replaces is not None:
            return (f"shorter plan: the validated plan of {_plural(event.replaces, 'action')} has a shortcut of "
                    f"{_plural(k, 'action')} (moves merged or dropped at the task level); validate the changed "
                    f"actions and keep it only if every one has motions")
        return ctx.strategy_info().candidate_text.format(actions=_plural(k, "action"))
    if isinstance(event, ActionValidated):
        kinds = ", ".join(str(m.kind) for m in event.action.motions)
        return f"motion validated: {ctx.action(event.node)} has collision-free motions ({kinds})"
    if isinstance(event, ActionFailed):
        k = len(event.pruned)
        if event.known:
            return (f"pruned by SPITE: {ctx.action(event.node)} has no motion: every roadmap way is cut by "
                    f"edges already found colliding with the objects standing where they are now "
                    f"(no motion validation needed)")
        text = (f"motion validation failed: {ctx.action(event.node)}: {event.reason}; "
                f"{_plural(k, 'node')} motion-pruned")
        if event.blockers:
            names = ", ".join(ctx.objects[j] for j in event.blockers)
            text += f"; in its way: {names} (the move waits until they have all moved)"
        return text
    if isinstance(event, Perturbation):
        obj = ctx.objects[event.obj]
        if event.node is None or event.buffer is None:
            return f"perturbation from node #{event.source} failed: {obj}: {event.reason}"
        return (f"perturbation: nothing left to expand, so move {obj} from node #{event.source} to buffer "
                f"{ctx.placements[event.buffer]} (the problem may be non-monotone)")
    if isinstance(event, Solved):
        s = event.stats
        return (f"solved: a validated plan of {_plural(len(event.plan.actions), 'action')} after "
                f"{_plural(s.candidates, 'candidate plan')} and {_plural(s.motion_validations, 'edge check')} "
                f"in {s.total_s:.1f} s")
    if isinstance(event, Failed):
        return f"failed: {event.reason}"
    return type(event).__name__


@dataclass(frozen=True)
class Step:
    """One solver event on the timeline."""

    index: int
    event: Event
    kind: StepKind
    sentence: str
    focus: int | None  # the tree node the step is about
    shown: int | None  # the node whose arrangement the shelf shows (the situation the action is tried in)
    changed: tuple[int, ...]  # nodes that appeared or changed status in this step
    landmark: Landmark | None = None  # what makes the step worth jumping to (None: an ordinary step)


@dataclass
class _State:
    nodes: dict[int, TreeNode] = field(default_factory=dict)
    q: dict[int, np.ndarray] = field(default_factory=dict)  # validated node -> arm configuration after its action

    def copy(self) -> _State:
        return _State(dict(self.nodes), dict(self.q))


class SearchTimeline:
    """The steps of one solver run so far; `append` each event as it comes."""

    def __init__(self, ctx: ExplainContext) -> None:
        self.ctx = ctx
        self.steps: list[Step] = []
        self._changes: list[list[TreeNode]] = []
        self._q: list[tuple[int, np.ndarray] | None] = []
        self._state = _State()
        self._checkpoints: list[_State] = []  # state after steps CHECKPOINT-1, 2*CHECKPOINT-1, ...
        self._landmarks: dict[Landmark, list[int]] = {m: [] for m in Landmark}  # step indices, ascending

    def __len__(self) -> int:
        return len(self.steps)

    def append(self, event: Event) -> Step:
        """Add the next event; returns its step."""
        st = self._state
        changes: list[TreeNode] = []
        q: tuple[int, np.ndarray] | None = None
        focus: int | None = None
        if isinstance(event, Expanded | ReachabilityPruned | Weighted | ActionValidated | ActionFailed):
            changes.append(event.node)
            focus = event.node.id
        if isinstance(event, ActionFailed):
            for i in event.pruned:
                old = st.nodes.get(i)
                if i != event.node.id and old is not None and old.status not in (REACH_PRUNED, SPITE_PRUNED):
                    changes.append(replace(old, status=MOTION_PRUNED))
        if isinstance(event, ActionValidated):
            q = (event.node.id, np.asarray(event.action.motions[-1].path[-1], dtype=float))
        if isinstance(event, CandidatePlan):
            leaf = st.nodes.get(event.nodes[-1])
            focus = event.nodes[-1]
            if leaf is not None:
                changes.append(replace(leaf, status=CANDIDATE))
        if isinstance(event, Perturbation):
            focus = event.source if event.node is None else event.node.id
            if event.node is not None:
                changes.append(event.node)
        if isinstance(event, Solved) and event.plan.node_ids:
            focus = event.plan.node_ids[-1]
        for n in changes:
            st.nodes[n.id] = n
        if q is not None:
            st.q[q[0]] = q[1]
        shown = focus
        if isinstance(event, ReachabilityPruned | Weighted | ActionFailed) and event.node.parent is not None:
            shown = event.node.parent
        mark = landmark_of(event)
        step = Step(len(self.steps), event, kind_of(event), explain(event, self.ctx), focus, shown,
                    tuple(dict.fromkeys(n.id for n in changes)), mark)
        if mark is not None:
            self._landmarks[mark].append(step.index)
        self.steps.append(step)
        self._changes.append(changes)
        self._q.append(q)
        if len(self.steps) % CHECKPOINT == 0:
            self._checkpoints.append(st.copy())
        return step

    def _state_at(self, k: int) -> _State:
        """The tree's state after step k."""
        k = min(k, len(self.steps) - 1)
        if k == len(self.steps) - 1:
            return self._state
        c = (k + 1) // CHECKPOINT
        st = self._checkpoints[c - 1].copy() if c > 0 else _State()
        for j in range(c * CHECKPOINT, k + 1):
            for n in self._changes[j]:
                st.nodes[n.id] = n
            q = self._q[j]
            if q is not None:
                st.q[q[0]] = q[1]
        return st

    def nodes_at(self, k: int) -> list[TreeNode]:
        """The tree's nodes as they stood after step k (by id); empty before the first step (k < 0)."""
        if k < 0 or not self.steps:
            return []
        return sorted(self._state_at(k).nodes.values(), key=lambda n: n.id)

    def node_at(self, k: int, node_id: int | None) -> TreeNode | None:
        if node_id is None or k < 0 or not self.steps:
            return None
        return self._state_at(k).nodes.get(node_id)

    def robot_at(self, k: int, home: np.ndarray) -> np.ndarray:
        """Where the arm is in the arrangement step k shows: after the action into the nearest validated
        ancestor of the shown node (home for the root or if none is validated yet)."""
        if k < 0 or not self.steps:
            return home
        st = self._state_at(k)
        nid = self.steps[k].shown
        while nid is not None:
            if nid in st.q:
                return st.q[nid]
            node = st.nodes.get(nid)
            nid = None if node is None else node.parent
        return home

    def highlight(self, k: int, fade: int = FADE_STEPS) -> dict[int, float]:
        """Node id -> highlight strength in (0, 1] for nodes changed in the last `fade` steps up to k
        (1 for step k's own changes, fading linearly over the following steps)."""
        out: dict[int, float] = {}
        for j in range(max(0, k - fade + 1), k + 1):
            for i in self.steps[j].changed:
                out[i] = 1.0 - (k - j) / fade
        return out

    def recent(self, k: int, count: int = 4) -> Sequence[Step]:
        """Step k and the `count - 1` before it, newest first."""
        return self.steps[max(0, k - count + 1): k + 1][::-1]

    def steps_about(self, node_id: int) -> list[Step]:
        """Every step whose focus is this node (for a node's details)."""
        return [s for s in self.steps if s.focus == node_id]

    def landmarks(self, kinds: Iterable[Landmark] = LANDMARKS) -> list[Step]:
        """The steps of these landmark kinds, in timeline order (the filtered list the panel shows)."""
        idx = sorted(i for m in set(kinds) for i in self._landmarks[m])
        return [self.steps[i] for i in idx]

    def next_landmark(self, k: int, kind: Landmark, forward: bool = True) -> int | None:
        """The first step of `kind` after step k (`forward`) or the last one before it; None if there is none.
        k may be -1 (before the first step) or past the end."""
        idx = self._landmarks[kind]
        if forward:
            i = bisect_right(idx, k)
            return idx[i] if i < len(idx) else None
        i = bisect_left(idx, k)
        return idx[i - 1] if i > 0 else None

    def landmark_rank(self, k: int, kind: Landmark) -> tuple[int, int]:
        """(how many steps of `kind` are at or before step k, how many there are): 'candidate 2 of 5'."""
        idx = self._landmarks[kind]
        return bisect_right(idx, k), len(idx)
