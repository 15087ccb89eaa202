"""Failure learning: moves whose motions failed, remembered with the objects around them.

A move (object, from, to) whose motions failed among some occupied placements fails again among any
superset of them (more objects only take grasps and roadmap edges away), so the searches that learn
("buffers", "staged") never try it there again (`Stats.learned_prunes` counts the moves skipped). A
failed transit (no pick grasp of the object reachable) fails whatever the target: it is remembered for
every target (-1). With a SPITE, a strategy that asks for it also names the objects in the way of the
failed motion (slrs.rearrange.blockers): the move then waits until their placements are all empty.

Two generalisations keep one blocked motion from failing again and again (on shelf_wide at 16 objects a
pick failed over 500 times in one query, each time after an unrelated object had moved):

- a transfer that fails into the same target from a second placement with blockers in common is a
  blocked *place*: placing the object there waits for those blockers, wherever it comes from (`ANY`);
- a placement named as a blocker of one move's failures `HARD_REPEATS` times is learned as a proof: the
  move fails while it is occupied, like an exact failure. A re-plan that drops the named blockers (they
  may leave no plan) no longer tries it again after moving some object that was not in its way.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING

from slrs.rearrange.blockers import BlockerFinder
from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.events import Stats
from slrs.rearrange.motion import MotionStage
from slrs.rearrange.problem import Problem
from slrs.rearrange.taskmodel import TaskModel, bits
from slrs.roadmap.lazy import EdgeValidator
from slrs.workspace import Workspace

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

ANY = -2  # a learned key's `from` for a place that fails from wherever the object comes
HARD_REPEATS = 3  # times a placement is named in the way of one move before it counts as a proof


class FailureMemory:
    """The moves learned to fail in one query, and the blockers named for them.

    `blockers_on` switches the named blockers off while a planner plans without them (they are a
    generalisation of one failure and may leave no plan); the failures themselves always count.
    """

    def __init__(self, ws: Workspace, problem: Problem, reach: Reachability, task: TaskModel, stats: Stats,
                 spite: Spite | None, validator: EdgeValidator) -> None:
        self.ws, self.problem, self.reach, self.task, self.stats = ws, problem, reach, task, stats
        self.spite, self.validator = spite, validator
        # moves (object, from, to) whose motions failed, with the occupancy (bitmask) they failed among
        self.move_fails: dict[tuple[int, int, int], list[int]] = {}
        # the same moves (target -1: any) -> placements that must all be empty before they are tried again
        # (the objects found in the way of their failed motions; slrs.rearrange.blockers, needs a SPITE)
        self.must_clear: dict[tuple[int, int, int], int] = {}
        # (object, from) -> the targets (>= 0) with entries in move_fails (and so maybe in must_clear)
        self.learned_to: dict[tuple[int, int], set[int]] = {}
        # per learned key: how often each placement was named as a blocker of its failures
        self.repeats: dict[tuple[int, int, int], dict[int, int]] = {}
        # per (object, target): the placements it left when a transfer there failed, and the blockers in common
        self.place_fails: dict[tuple[int, int], tuple[set[int], int]] = {}
        self.blocker_finder: BlockerFinder | None = None
        self.blockers_on = True

    @contextmanager
    def without_blockers(self) -> Iterator[None]:
        """Plan under the failures alone (and the hard rules learned from them) for a while, the named blockers
        switched off."""
        was, self.blockers_on = self.blockers_on, False
        try:
            yield
        finally:
            self.blockers_on = was

    def known_to_fail(self, o: int, frm: int, to: int, occ: int) -> bool:
        """Did moving o from `frm` to `to` (or picking o at `frm` at all) fail its motions among a subset
        of the placements in `occ`? (More objects only remove free grasps and roadmap edges, so it would
        fail again.) Or is one of the placements found in the way of such a failure still occupied?"""
        clear = self.must_clear  # (a hot path of the task planners: plain lookups, no generators)
        if clear and self.blockers_on and (clear.get((o, frm, to), 0) | clear.get((o, frm, -1), 0)
                                           | clear.get((o, ANY, to), 0)) & occ:
            return True
        fails = self.move_fails
        if not fails:
            return False
        for key in ((o, frm, to), (o, frm, -1), (o, ANY, to)):
            for m in fails.get(key, ()):
                if m & occ == m:
                    return True
        return False

    def allowed(self, o: int, frm: int, to: int, occ: int) -> bool:
        """Not a move known to fail its motions among these objects (the staged planner's filter)."""
        if self.known_to_fail(o, frm, to, occ):
            self.stats.learned_prunes += 1
            return False
        return True

    def forbidden(self, o: int, frm: int, occ: int, targets: int) -> int:
        """The targets (a bitmask, among `targets`) `allowed` would refuse for o leaving `frm` among `occ`,
        counted as learned prunes as `allowed` counts them: one lookup per object instead of per target."""
        if self.known_to_fail(o, frm, -1, occ):
            out = targets
        else:
            out = 0
            for to in self.learned_to.get((o, frm), set()) | self.learned_to.get((o, ANY), set()):
                if (targets >> to) & 1 and self.known_to_fail(o, frm, to, occ):
                    out |= 1 << to
        self.stats.learned_prunes += out.bit_count()
        return out

    def clear_first(self, o: int, frm: int, to: int) -> int:
        """Placements that must be empty before o may leave `frm` (for `to`; -1: for any target)."""
        clear = self.must_clear
        if not clear or not self.blockers_on:
            return 0
        return clear.get((o, frm, -1), 0) | (clear.get((o, frm, to), 0) | clear.get((o, ANY, to), 0) if to >= 0 else 0)

    def learn(self, arr: Arrangement, robot: int, o: int, to_p: int, stage: MotionStage,
              name_blockers: bool) -> tuple[int, ...]:
        """Remember that moving o from arrangement `arr` (the arm at roadmap node `robot`) to `to_p` failed
        at `stage`. With a SPITE and `name_blockers` (or a finder already given), the objects in the way of
        the failed motion are named and the move waits until their placements are all empty; they are
        returned (object indices)."""
        frm = arr[o]
        occ = self.task.occupancy(arr) & ~(1 << frm)
        to = -1 if stage in (MotionStage.TRANSIT, MotionStage.NO_PICK_GRASP) else to_p
        self.move_fails.setdefault((o, frm, to), []).append(occ)
        if to >= 0:
            self.learned_to.setdefault((o, frm), set()).add(to)
        finder = self.blocker_finder
        if finder is None and self.spite is not None and name_blockers:
            finder = self.blocker_finder = BlockerFinder(self.ws, self.problem, self.reach, self.spite,
                                                         self.validator)
        if finder is None or stage not in (MotionStage.TRANSIT, MotionStage.TRANSFER):
            return ()
        found = finder.transit(arr, robot, o) if stage == MotionStage.TRANSIT else finder.transfer(arr, o, to)
        found &= occ
        if not found:
            return ()
        self.stats.learned_blockers += 1
        self.must_clear[(o, frm, to)] = self.must_clear.get((o, frm, to), 0) | found
        self._generalise((o, frm, to), found)
        return tuple(j for j, q in enumerate(arr) if j != o and (found >> q) & 1)

    def _generalise(self, key: tuple[int, int, int], found: int) -> None:
        """The module doc's two generalisations of a failure whose blockers (placements `found`) were named."""
        o, frm, to = key
        if to >= 0:
            left, common = self.place_fails.get((o, to), (set(), -1))
            common &= found
            left.add(frm)
            self.place_fails[(o, to)] = (left, common)
            if len(left) >= 2 and common:
                self.must_clear[(o, ANY, to)] = self.must_clear.get((o, ANY, to), 0) | common
                self.learned_to.setdefault((o, ANY), set()).add(to)
                self._repeat((o, ANY, to), common)
        self._repeat(key, found)

    def _repeat(self, key: tuple[int, int, int], found: int) -> None:
        """Count, per placement, the failures of `key` that named it; one named `HARD_REPEATS` times becomes a
        hard rule on its own (the blockers named vary with where the arm comes from: the intersection of all
        the sets named soon empties, while the placement in the way stays among them)."""
        counts = self.repeats.setdefault(key, {})
        for q in bits(found):
            counts[q] = counts.get(q, 0) + 1
            if counts[q] == HARD_REPEATS:
                self.move_fails.setdefault(key, []).append(1 << q)
                self.stats.learned_hard += 1
