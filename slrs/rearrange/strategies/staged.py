"""The "staged" strategy: task plans for dense shelves, made into branches and validated lazily.

A task plan (slrs.rearrange.direct: straight to the goals where it can, else goal by goal,
slrs.rearrange.staged) from the deepest validated node becomes a branch of the tree and is validated
as a candidate plan; a move whose motions fail is learned (never planned again among a superset of
the objects it failed among; with a SPITE, the objects found in its way must be cleared first). The
rest of the plan is then repaired around the failed move (slrs.rearrange.repair) if that is no longer
than planning again, from the nearest validated ancestor that has a plan. sLRS re-chooses the plan's
buffers by SPITE's likelihood. A validated plan is shortened (slrs.rearrange.shortening).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import TYPE_CHECKING

from slrs.rearrange.direct import REPLAN_ROLLOUTS, ROLLOUTS, DirectPlanner
from slrs.rearrange.events import NO_PLAN, Event, Failed, FailureKind, Solved
from slrs.rearrange.repair import repair
from slrs.rearrange.search import SearchCore, SearchNode, SearchStrategy
from slrs.rearrange.shortening import shorten_validated
from slrs.rearrange.taskplans import occupancy_reachable, rebuffer
from slrs.rearrange.validation import validate

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

# A re-plan under learned blockers may spend this many times the first plan's A* expansions (at least
# the minimum) before planning without them
BLOCKER_PLAN_FACTOR, BLOCKER_PLAN_MIN = 3, 2000


class StagedSearch(SearchStrategy):
    """The staged driver: plan, grow, validate, learn, plan again."""

    learns_failures = True
    names_blockers = True

    def __init__(self, core: SearchCore, spite: Spite | None) -> None:
        super().__init__(core, spite)
        self.plan_cost = 0  # A* expansions of the first staged plan (bounds the tries with learned blockers)

    def search(self, root: SearchNode) -> Generator[Event, None, Solved | Failed]:
        core, memory = self.core, self.core.memory
        planner = DirectPlanner(core.task, allowed=memory.allowed, check=lambda: core.check_time(planner.expansions),
                                clear=memory.clear_first, forbidden=memory.forbidden)
        goal = tuple(core.problem.goal)
        n, mended = root, None
        while True:
            core.check_time()
            moves, start, named = self.plan(planner, n)
            if mended is not None and (moves is None or n.depth + len(mended) <= start.depth + len(moves)):
                moves, start, named = mended, n, True  # the repaired plan: no longer than planning again
                core.stats.plan_repairs += 1
            if moves is None:
                if occupancy_reachable(core.task, tuple(core.problem.start), goal) is False:
                    return core.failed("no plan exists: the goal's occupied placements cannot be reached from the "
                                       "start's under the reachability constraints", FailureKind.EXHAUSTED)
                return core.failed(f"{NO_PLAN} (the goal-by-goal planner found no plan under the reachability "
                                   f"constraints and the motions learned to fail)", FailureKind.EXHAUSTED)
            if core.spite is not None:
                memory.blockers_on = named  # buffers re-chosen under the rules the plan was made with
                try:
                    moves = rebuffer(core.task, start.arr, moves, core.buffer_score, memory.allowed)
                finally:
                    memory.blockers_on = True
            leaf = yield from core.grow(start, moves)
            if (yield from validate(core, leaf, candidate=True)):
                return (yield from shorten_validated(core, leaf))
            n = next(a for a in reversed(core.branch(leaf)) if a.actual)
            score = core.buffer_score if core.spite is not None else None
            mended = repair(core.task, n.arr, moves[n.depth - start.depth:], memory.allowed, score)

    def plan(self, planner: DirectPlanner, n: SearchNode) -> tuple[list[tuple[int, int]] | None, SearchNode, bool]:
        """A task plan from n's deepest validated ancestor: (moves, the node they start from, whether
        the learned blockers were kept). With learned blockers, first a plan that clears them, from the
        deepest validated node and within a bounded effort (they are a generalisation and may leave no
        plan); then, and without them, from the deepest validated ancestor that has a plan."""
        core, memory = self.core, self.core.memory
        actual = [a for a in reversed(core.branch(n)) if a.actual]
        rollouts = ROLLOUTS if self.plan_cost == 0 else REPLAN_ROLLOUTS  # the first plan, or a re-plan
        if memory.must_clear:
            limit = max(BLOCKER_PLAN_MIN, BLOCKER_PLAN_FACTOR * self.plan_cost)
            moves = planner.solve(actual[0].arr, max_expansions=limit, rollouts=rollouts)
            core.stats.expansions = planner.expansions
            if moves is not None:
                return moves, actual[0], True
            core.stats.blocker_resets += 1
        with memory.without_blockers():
            for a in actual:
                before = planner.expansions
                moves = planner.solve(a.arr, rollouts=rollouts)
                core.stats.expansions = planner.expansions
                if not self.plan_cost:
                    self.plan_cost = planner.expansions - before
                if moves is not None:
                    return moves, a, False
        return None, n, False
