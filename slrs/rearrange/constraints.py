"""Reachability constraints (Wang et al. 2022): grasp-level dependencies found without motion planning.

Every grasp knows which placements would block it, per shape of the object
standing there (GraspSet.pick_blockers for the empty arm approaching,
place_blockers while carrying); each object uses the grasps of its own shape,
and is blocked by the others according to theirs. Moving object o from
its current placement to its goal needs a pick grasp at the current placement
and a place grasp at the goal that no other object blocks as they stand. LRS's
two rules, evaluated on the arrangement itself:

- instant check: the move is pruned if every pick grasp or every place grasp is
  blocked by the other objects now (or the goal is occupied);
- forward check: the move is pruned if, afterwards, some object not yet at its
  goal has every grasp at its current placement (or at its goal) blocked by
  objects already at their goals. In a monotone continuation those objects
  never move again, so that object would be stuck forever.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from slrs.core.errors import SlrsError
from slrs.grasping.grasps import GraspSet

Arrangement = tuple[int, ...]


class Rule(StrEnum):
    """The reachability rule a pruned move breaks."""

    OCCUPIED = "occupied"  # another object stands on the goal
    PICK = "pick"  # instant check: every pick grasp is blocked now
    PLACE = "place"  # instant check: every place grasp at the goal is blocked now
    FORWARD_PICK = "forward-pick"  # forward check: another object could never be picked again
    FORWARD_PLACE = "forward-place"  # forward check: another object could never be placed at its goal

    @property
    def forward(self) -> bool:
        return self in (Rule.FORWARD_PICK, Rule.FORWARD_PLACE)

    @property
    def grasp(self) -> str:
        """Which grasps are blocked: "pick" or "place" ("" for OCCUPIED)."""
        return {Rule.PICK: "pick", Rule.FORWARD_PICK: "pick",
                Rule.PLACE: "place", Rule.FORWARD_PLACE: "place"}.get(self, "")


@dataclass(frozen=True)
class Violation:
    """Why a move is pruned, for the event stream and the workbench."""

    rule: Rule
    obj: int  # the object whose grasps are blocked (for forward rules: the stuck one)
    placement: int
    blockers: tuple[int, ...]  # objects that block it

    def describe(self, names: tuple[str, ...], placement_names: list[str]) -> str:
        who = ", ".join(names[b] for b in self.blockers)
        where = placement_names[self.placement]
        if self.rule == Rule.OCCUPIED:
            return f"goal {where} of {names[self.obj]} is occupied by {who}"
        kind = self.rule.grasp
        if self.rule.forward:
            return f"{names[self.obj]} could never be {kind}ed at {where} again: blocked by {who} at their goals"
        return f"every {kind} grasp of {names[self.obj]} at {where} is blocked by {who}"


REACHABILITY_MODES = ("approach", "grasp")


class Reachability:
    """The constraints of one problem; arrangements are tuples of placement indices per object.

    `shapes[i]` is object i's shape index (GraspSet.shape); all 0 when omitted.
    """

    def __init__(self, grasps: GraspSet, goal: Arrangement, shapes: tuple[int, ...] | None = None,
                 mode: str = "approach") -> None:
        if mode not in REACHABILITY_MODES:
            raise SlrsError(f"unknown reachability mode {mode!r} (choose one of {', '.join(REACHABILITY_MODES)})")
        self.grasps = grasps
        self.goal = tuple(goal)
        self.mode = mode
        self.pick_table, self.place_table = grasps.tables(mode)  # (G, P, S)
        self.shapes = tuple(int(s) for s in shapes) if shapes else (0,) * len(self.goal)
        _, P, S = grasps.pick_blockers.shape
        self._of = [[grasps.of_placement(p, s) for s in range(S)] for p in range(P)]

    def free_grasps(self, p: int, occupied: np.ndarray | list[int], carrying: bool = False, shape: int = 0,
                    occupied_shapes: np.ndarray | list[int] | None = None) -> np.ndarray:
        """Grasps of placement p for an object of `shape`, not blocked by objects on `occupied` placements
        (of `occupied_shapes`, default 0), in stored order."""
        g = self._of[p][shape]
        table = self.place_table if carrying else self.pick_table
        occ = np.asarray(list(occupied), dtype=int)
        if len(occ) == 0 or len(g) == 0:
            return g
        occ_s = np.zeros(len(occ), int) if occupied_shapes is None else np.asarray(list(occupied_shapes), dtype=int)
        return g[~table[g[:, None], occ[None, :], occ_s[None, :]].any(axis=1)]

    def object_grasps(self, o: int, p: int, arr: Arrangement, carrying: bool = False) -> np.ndarray:
        """Grasps of object o (its shape) at placement p not blocked by the other objects as they stand in arr."""
        others = [j for j in range(len(arr)) if j != o]
        return self.free_grasps(p, [arr[j] for j in others], carrying, self.shapes[o],
                                [self.shapes[j] for j in others])

    def _blocked(self, o: int, p: int, arr: Arrangement, carrying: bool,
                 only: list[int] | None = None) -> tuple[int, ...] | None:
        """Objects blocking every grasp of o at p (None if some grasp is free)."""
        others = [j for j in range(len(arr)) if j != o and (only is None or j in only)]
        occ = [arr[j] for j in others]
        if len(self.free_grasps(p, occ, carrying, self.shapes[o], [self.shapes[j] for j in others])):
            return None
        table = self.place_table if carrying else self.pick_table
        g = self._of[p][self.shapes[o]]
        return tuple(j for j in others if len(g) and table[g, arr[j], self.shapes[j]].any())

    def violates(self, o: int, arr: Arrangement) -> Violation | None:
        """Is moving object o from arr[o] to its goal pruned? The reason, or None if it may be tried."""
        return self.instant(o, arr, self.goal[o]) or self.forward(o, arr)

    def instant(self, o: int, arr: Arrangement, to: int) -> Violation | None:
        """The instant check for moving o from arr[o] to any placement `to` (its goal or a buffer)."""
        occupant = [j for j in range(len(arr)) if j != o and arr[j] == to]
        if occupant:
            return Violation(Rule.OCCUPIED, o, to, tuple(occupant))
        b = self._blocked(o, arr[o], arr, carrying=False)
        if b is not None:
            return Violation(Rule.PICK, o, arr[o], b)
        b = self._blocked(o, to, arr, carrying=True)
        if b is not None:
            return Violation(Rule.PLACE, o, to, b)
        return None

    def forward(self, o: int, arr: Arrangement) -> Violation | None:
        """After moving o to its goal, is another object stuck behind objects that are all at their goals?"""
        after = list(arr)
        after[o] = self.goal[o]
        at_goal = [j for j in range(len(after)) if after[j] == self.goal[j]]
        for i in range(len(after)):
            if i in at_goal:
                continue
            b = self._blocked(i, after[i], tuple(after), carrying=False, only=at_goal)
            if b is not None and o in b:
                return Violation(Rule.FORWARD_PICK, i, after[i], b)
            b = self._blocked(i, self.goal[i], tuple(after), carrying=True, only=at_goal)
            if b is not None and o in b:
                return Violation(Rule.FORWARD_PLACE, i, self.goal[i], b)
        return None

    def movable(self, o: int, arr: Arrangement, to: int) -> bool:
        """Can o be picked where it stands and placed on `to` (a buffer), given the others?"""
        others = [arr[j] for j in range(len(arr)) if j != o]
        if to in others:
            return False
        return bool(len(self.object_grasps(o, arr[o], arr)) and len(self.object_grasps(o, to, arr, carrying=True)))
