"""LRS vs sLRS on the edited problem, with the same seed: both runs recorded event by event, so the Solver tab
can step their two trees together, mark where the searches first part and compare their counters (and draw the
final statistics as a bar chart).

Both run with their own SPITE (loaded from the cache), so the workbench's live labels are untouched while the
comparison runs in the background. No viser here.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

from slrs_app.model.timeline import ExplainContext, SearchTimeline, Step, StepKind

from slrs import (
    ALGORITHMS,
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
    Solver,
    Spite,
    Stats,
    TreeNode,
    Weighted,
    Workspace,
)

COUNTED = (StepKind.EXPAND, StepKind.REACH_PRUNE, StepKind.WEIGH, StepKind.CANDIDATE, StepKind.VALIDATED,
           StepKind.MOTION_PRUNE, StepKind.PERTURB)


def _node_key(n: TreeNode | None) -> tuple[Hashable, ...]:
    if n is None:
        return (None,)
    return (n.id, n.parent, n.moved, n.from_p, n.to_p)


def event_key(ev: Event) -> tuple[Hashable, ...]:
    """What a step did, as far as the two searches can be compared: its kind and the node and action it is about,
    never the weight (sLRS weighs actions by SPITE, LRS gives every action weight 1, so weights differ from the
    first weighing on even while both searches still make the same moves)."""
    name = type(ev).__name__
    if isinstance(ev, Expanded | Weighted | ActionValidated):
        return (name, *_node_key(ev.node))
    if isinstance(ev, ReachabilityPruned):
        return (name, *_node_key(ev.node), ev.reason)
    if isinstance(ev, ActionFailed):
        return (name, *_node_key(ev.node), ev.pruned)
    if isinstance(ev, CandidatePlan):
        return (name, ev.nodes)
    if isinstance(ev, Perturbation):
        return (name, ev.source, ev.obj, ev.buffer, *_node_key(ev.node))
    if isinstance(ev, Solved):
        return (name, tuple(ev.plan.node_ids))
    if isinstance(ev, Failed):
        return (name, ev.reason)
    return (name,)


def first_divergence(a: Sequence[Event], b: Sequence[Event]) -> int | None:
    """The first step (0-based) at which two event streams do something different (see `event_key`); the length
    of the shorter one if it is a prefix of the other; None if they are the same."""
    for i, (x, y) in enumerate(zip(a, b)):
        if event_key(x) != event_key(y):
            return i
    return None if len(a) == len(b) else min(len(a), len(b))


def first_weight_difference(a: Sequence[Event], b: Sequence[Event]) -> int | None:
    """The first step at which both streams weigh the same action with different weights (None if never)."""
    for i, (x, y) in enumerate(zip(a, b)):
        if isinstance(x, Weighted) and isinstance(y, Weighted) and event_key(x) == event_key(y) \
                and abs(x.weight - y.weight) > 1e-12:
            return i
    return None


@dataclass
class PairedRun:
    """LRS and sLRS on one problem with one seed, every event recorded: `timelines[alg]`, `stats[alg]`."""

    problem: Problem
    seed: int
    budget_s: float
    events: dict[str, list[Event]]
    timelines: dict[str, SearchTimeline]
    stats: dict[str, Stats]
    divergence: int | None  # first step where the searches part (None: they never do)
    weights_differ: int | None  # first step where they weigh the same action differently

    def __len__(self) -> int:
        """Steps on the shared timeline: those of the longer run."""
        return max(len(t) for t in self.timelines.values())

    def step_index(self, alg: str, k: int) -> int:
        """The step of `alg`'s run shown at shared step k (a finished run stays on its last step)."""
        return min(k, len(self.timelines[alg]) - 1)

    def step(self, alg: str, k: int) -> Step:
        return self.timelines[alg].steps[self.step_index(alg, k)]

    def counters(self, k: int) -> dict[str, dict[str, int]]:
        """Per algorithm, how many steps of each kind it has made up to shared step k, and its tree's size then."""
        out: dict[str, dict[str, int]] = {}
        for alg, tl in self.timelines.items():
            j = self.step_index(alg, k)
            kinds = Counter(str(s.kind) for s in tl.steps[: j + 1])
            row = {str(kind): kinds.get(str(kind), 0) for kind in COUNTED}
            row["tree nodes"] = len(tl.nodes_at(j))
            out[alg] = row
        return out


def run_both(ws: Workspace, problem: Problem, budget_s: float, seed: int, strategy: str = "auto",
             reachability: str | None = None) -> PairedRun:
    """Run LRS and sLRS to the end on `problem` with `seed` (both with `strategy` and the `reachability`
    tables, None: the scene's), recording every event."""
    spite = Spite.build(ws)  # its own SPITE (from the cache), so the workbench's labels are untouched
    events: dict[str, list[Event]] = {}
    timelines: dict[str, SearchTimeline] = {}
    stats: dict[str, Stats] = {}
    for alg in ALGORITHMS:
        solver = Solver(ws, problem, alg, budget_s, seed, spite=spite, strategy=strategy, reachability=reachability)
        tl = SearchTimeline(ExplainContext.of(problem, alg, strategy))
        evs: list[Event] = []
        for ev in solver.events():
            evs.append(ev)
            tl.append(ev)
        last = evs[-1] if evs else None
        stats[alg] = last.stats if isinstance(last, Solved | Failed) else solver.stats()
        events[alg], timelines[alg] = evs, tl
    a, b = events["lrs"], events["slrs"]
    return PairedRun(problem, seed, budget_s, events, timelines, stats, first_divergence(a, b),
                     first_weight_difference(a, b))


def compare(ws: Workspace, problem: Problem, budget_s: float, seed: int, strategy: str = "auto",
            reachability: str | None = None) -> dict[str, Stats]:
    """Final statistics of LRS and of sLRS on `problem`."""
    return run_both(ws, problem, budget_s, seed, strategy, reachability).stats
