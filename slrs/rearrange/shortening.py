"""Plan shortening: a validated plan made shorter at the task level, and the probe for the task optimum.

The searches that plan with buffers ("buffers", "staged") often validate a plan longer than needed
(a move whose motions fail is planned around from where the plan had got to). The pass re-checks it
exactly first (so a verified plan is in hand), then looks for a shorter plan avoiding the moves
learned to fail: a new straight-to-goal plan from the start (slrs.rearrange.direct), shortcuts by
optimal.improve, then the optimum under the reachability tables by optimal.optimum where it is
within reach. A shorter plan becomes a branch from the last validated node it shares and is
validated like any candidate plan.
"""

from __future__ import annotations

import time
from collections.abc import Generator

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.direct import DirectPlanner
from slrs.rearrange.events import Event, Failed, Solved
from slrs.rearrange.motion import BudgetExceeded
from slrs.rearrange.optimal import improve, optimum
from slrs.rearrange.search import SearchCore, SearchNode
from slrs.rearrange.taskplans import Move, rebuffer
from slrs.rearrange.validation import validate

# The plan-shortening pass on a validated plan: at most this many shorter plans kept, and this many shorter
# candidates that failed their validation (each failure is learned, so the next candidate avoids it; on
# shelf_wide at 16 objects a 38-action plan's first shorter candidates, 24-26 actions, failed one after another)
SHORTEN_ROUNDS, SHORTEN_FAILS = 4, 13
# The shortening pass's search for the task-level optimum, in successors its A* generates over all rounds
# (about 15 us each in Python at 9 objects on shelf_3x6, idle; more with more objects): first a probe, then the rest
# only if the bound the probe proved is within OPTIMUM_GAP actions of the shortcut plan (on 12-object or wide
# shelves it is not: A* would spend the budget there without finishing, so the pass stops looking for the optimum).
OPTIMUM_WORK, OPTIMUM_PROBE, OPTIMUM_GAP = 600_000, 50_000, 5


def shorten_validated(core: SearchCore, leaf: SearchNode) -> Generator[Event, None, Solved | Failed]:
    """The plan-shortening pass on the validated plan ending at leaf; the query's final event.

    A shorter candidate is kept only if every action has motions and the whole plan passes the same
    exact re-check. Repeated while that gives shorter plans, at most SHORTEN_ROUNDS kept and
    SHORTEN_FAILS failed candidates, and only while the budget leaves time for the re-check (estimated
    from the first one's). A plan the optimum matches ends it."""
    t0 = time.perf_counter()
    best, result = leaf, core.solved(leaf)
    if isinstance(result, Failed):
        return result
    check_s = (time.perf_counter() - t0) / max(1, leaf.depth)  # the exact re-check's seconds per action
    core.stats.first_plan_s, core.stats.first_plan_length = core.t(), leaf.depth
    left, kept, failed = OPTIMUM_WORK, 0, 0
    while kept < SHORTEN_ROUNDS and failed < SHORTEN_FAILS:
        branch = core.branch(best)
        moves = [(c.moved, c.to_p) for c in branch[1:]]
        try:
            new, left = shorter(core, branch[0].arr, moves, left,  # type: ignore[arg-type]
                                reserve=2.0 * check_s * len(moves))
        except BudgetExceeded:
            break
        if len(new) >= len(moves):
            break
        k = next((i for i, (m, x) in enumerate(zip(new, moves)) if m != x), len(new))
        if core.spite is not None:
            new = new[:k] + rebuffer(core.task, branch[k].arr, new[k:], core.buffer_score, core.memory.allowed)
        try:
            cand = yield from core.grow(branch[k], new[k:])
            ok = yield from validate(core, cand, candidate=True, replaces=len(moves))
        except BudgetExceeded:
            break
        if not ok:
            failed += 1
            continue
        kept += 1
        if core.deadline - time.perf_counter() < 2.0 * check_s * len(new):
            break  # no time left to re-check it: keep the verified plan
        if isinstance(core.solved(cand), Solved):
            core.stats.shortened += len(moves) - len(new)
            best = cand
    return core.solved(best, verified=True)


def shorter(core: SearchCore, start: Arrangement, moves: list[Move], left: int, reserve: float
            ) -> tuple[list[Move], int]:
    """A plan shorter than `moves` at the task level, or `moves` if none is found; and the optimum
    search's work left (of OPTIMUM_WORK). First the straight-to-goal planner's best plan from the start
    under the moves learned to fail and the blockers named for them (direct.DirectPlanner.improve) if it is
    shorter, then optimal.improve's shortcuts of the shorter of the two, then the optimum (which also
    proves a plan shortest: `Stats.task_optimum`, if no move has been learned to fail). The planning stops
    (BudgetExceeded) once less than `reserve` seconds are left, the time a shorter plan's exact re-check
    would need."""

    def check() -> None:
        if time.perf_counter() > core.deadline - reserve:
            raise BudgetExceeded("no time left to re-check a shorter plan")

    allowed, stats = core.memory.allowed, core.stats
    planner = DirectPlanner(core.task, allowed=allowed, check=check, clear=core.memory.clear_first)
    fresh = planner.improve(start)  # straight-to-goal plans under the moves learned to fail so far
    stats.expansions += planner.expansions
    if fresh is not None and len(fresh) < len(moves):
        moves = fresh
    new, spent = improve(core.task, start, moves, allowed, check=check)
    stats.expansions += spent
    if left <= 0:
        return new, left
    try:
        opt = optimum(core.task, start, 1 << 30, allowed, check, max_work=min(left, OPTIMUM_PROBE))
        work = opt.work
        stats.expansions += opt.expansions
        if opt.moves is None and not opt.impossible:
            if len(new) - opt.bound > OPTIMUM_GAP or left <= work:
                return new, 0  # out of A*'s reach here: not tried again in later rounds
            opt = optimum(core.task, start, 1 << 30, allowed, check, max_work=left - work)  # further
            work += opt.work
            stats.expansions += opt.expansions
    except BudgetExceeded:
        return new, 0  # the shortcut plan may still fit in the time left
    left = max(0, left - work)
    if opt.moves is None:
        return new, left
    if not core.memory.move_fails:
        stats.task_optimum = len(opt.moves)
    return (opt.moves if len(opt.moves) < len(new) else new), left
