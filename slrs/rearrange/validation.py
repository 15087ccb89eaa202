"""Candidate validation: a branch's actions sent to the lazy motion layer, from its nearest validated node down.

A failed action prunes its subtree (a motion prune); a strategy that learns failures remembers the
move (slrs.rearrange.learning), and the moves skipped as duplicates of the pruned arrangements get
their chance again (the strategy's `revive`).
"""

from __future__ import annotations

from collections.abc import Generator, Iterator

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.events import ActionFailed, ActionValidated, CandidatePlan, Event, NodeStatus
from slrs.rearrange.motion import MotionFailure
from slrs.rearrange.search import PRUNED, SearchCore, SearchNode


def validate(core: SearchCore, n: SearchNode, candidate: bool, replaces: int | None = None
             ) -> Generator[Event, None, bool]:
    """Validate the branch to n from its nearest actual ancestor. True if every action has motions.
    `candidate`: n is the goal leaf of a candidate plan; `replaces`: the length of the validated plan a
    shorter candidate would replace."""
    branch = core.branch(n)
    if candidate:
        core.stats.candidates += 1
        n.status = NodeStatus.CANDIDATE
        yield CandidatePlan(tuple(b.id for b in branch), core.t(), replaces)
    strategy = core.strategy
    for c in branch:
        if c.actual:
            continue
        assert c.parent is not None and c.moved is not None and c.to_p is not None  # not the root
        p = core.nodes[c.parent]
        assert p.robot is not None  # the branch is validated from the root down, so p is actual
        res = core.motion.move(p.arr, p.robot, c.moved, c.to_p, core.deadline, c.prefer)
        if isinstance(res, MotionFailure):
            pruned = motion_prune(core, c)
            core.stats.search_limit_prunes += res.search_limited
            blockers: tuple[int, ...] = ()
            if strategy.learns_failures:
                blockers = core.memory.learn(p.arr, p.robot, c.moved, c.to_p, res.stage, strategy.names_blockers)
                strategy.pruned(pruned)
            yield ActionFailed(c.snapshot(), res.reason, tuple(pruned), core.t(), blockers)
            for arr in {core.nodes[i].arr for i in pruned}:
                yield from revive(core, arr)
            return False
        c.actual, c.robot, c.action = True, res.end_node, res
        c.status = NodeStatus.VALIDATED
        yield ActionValidated(c.snapshot(), res, core.t())
    return True


def motion_prune(core: SearchCore, c: SearchNode) -> list[int]:
    """Prune c and its subtree (their motions cannot be had through c's action); the ids pruned."""
    core.stats.motion_prunes += 1
    stack, out = [c.id], []
    while stack:
        k = core.nodes[stack.pop()]
        if k.status not in (NodeStatus.REACH_PRUNED, NodeStatus.SPITE_PRUNED):  # leaves keep their own reason
            k.status, k.queued = NodeStatus.MOTION_PRUNED, False
            if core.alive.get(k.arr) == k.id:
                del core.alive[k.arr]
        out.append(k.id)
        stack.extend(k.children)
    return out


def revive(core: SearchCore, arr: Arrangement) -> Iterator[Event]:
    """Children skipped as duplicates of a now-pruned arrangement get their chance."""
    for pid, o, _to in core.skipped.pop(arr, []):
        p = core.nodes[pid]
        if p.status not in PRUNED and arr not in core.alive:
            yield from core.strategy.revive(p, o, arr)
