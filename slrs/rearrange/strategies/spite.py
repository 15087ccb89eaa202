"""The "spite" strategy: LRS's search, its perturbations chosen with SPITE (the paper's future work).

The perturbed object is the one whose removal frees the most of what is still pending: grasps of the
other objects' pending picks and places it blocks (reachability tables) plus the share of their SPITE
transfer paths it makes unknown; the buffer is the free placement blocking the fewest pending grasps
and goals, ties broken by the highest SPITE likelihood for the move. It needs a SPITE under LRS too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from slrs.rearrange.constraints import Arrangement
from slrs.rearrange.motion import arrange_spite
from slrs.rearrange.search import SearchCore
from slrs.rearrange.strategies.random import RandomPerturbations
from slrs.rearrange.weighting import transfer_estimate

if TYPE_CHECKING:
    from slrs.spite.labels import Spite


class SpitePerturbations(RandomPerturbations):
    """LRS's search with SPITE-guided perturbations."""

    def __init__(self, core: SearchCore, spite: Spite | None) -> None:
        super().__init__(core, spite)
        assert spite is not None, "the registry says the 'spite' strategy needs a SPITE"
        self.guide = spite  # the SPITE that chooses perturbations (sLRS's own, or one given to LRS)

    def moves(self, arr: Arrangement) -> tuple[int, list[tuple[int, int]]]:
        tries = self.guided_moves(arr)
        goal = self.core.problem.goal
        o = tries[0][0] if tries else next(j for j, p in enumerate(arr) if p != goal[j])
        return o, tries

    def pending_grasps(self, arr: Arrangement, skip: int) -> list[np.ndarray]:
        """Grasp rows of what is still pending for the objects not at their goal (except `skip`):
        their pick grasps where they stand and their place grasps at their goals."""
        core = self.core
        goal, g = core.problem.goal, core.ws.grasps
        out = []
        for i in range(core.problem.n):
            if i != skip and arr[i] != goal[i]:
                out.append(core.reach.pick_table[g.of_placement(arr[i])])
                out.append(core.reach.place_table[g.of_placement(goal[i])])
        return out

    def guided_moves(self, arr: Arrangement) -> list[tuple[int, int]]:
        """Up to two (object, buffer) moves to new arrangements.

        The object is the one (among those that can be picked now) whose removal frees the most
        of what is pending: the pending grasps its placement blocks or occupies (reachability
        tables) plus the share of each pending action's SPITE transfer path it makes unknown.
        Its buffers are the free placements it can reach that block the fewest pending grasps
        and goals, ties broken by the highest SPITE likelihood for the move. If every such move
        leads to an arrangement already in the tree, the next object in the ranking is tried.
        """
        core = self.core
        sp, names, goal = self.guide, core.problem.names, core.problem.goal
        movable = [o for o in range(core.problem.n) if arr[o] != goal[o]
                   and len(core.reach.object_grasps(o, arr[o], arr))]
        if not movable:
            return []
        paths = {i: transfer_estimate(core.ws, sp, names, arr, i, goal[i], core.reach, 2).edges or ()
                 for i in range(core.problem.n) if arr[i] != goal[i]}
        arrange_spite(core.ws, sp, names, arr)
        pending_goal = {goal[i]: i for i in paths}
        score = {}
        for c in movable:
            arm, held = sp.blocked(names[c])
            blocks = set(arm.tolist()) | set(held.tolist())
            s = float(sum(int(t[:, arr[c]].sum()) for t in self.pending_grasps(arr, c)))
            owner = pending_goal.get(arr[c])
            if owner is not None and owner != c:
                s += len(core.ws.grasps.of_placement(arr[c]))  # it stands on a pending goal
            s += sum(len(blocks.intersection(e)) / len(e) for i, e in paths.items() if i != c and e)
            score[c] = s
        out: list[tuple[int, int]] = []
        for c in sorted(movable, key=lambda c: (-score[c], c)):
            for b in self.guided_buffers(arr, c):
                if tuple(b if j == c else p for j, p in enumerate(arr)) not in core.alive:
                    out.append((c, b))
            if len(out) >= 2:
                break
        return out[:2]

    def guided_buffers(self, arr: Arrangement, o: int) -> list[int]:
        """Free placements o can reach, blocking the fewest pending grasps and goals; among the four
        best, ordered by that count and then by SPITE's likelihood for the move."""
        core = self.core
        goal = core.problem.goal
        pending_goals = {goal[i] for i in range(core.problem.n) if i != o and arr[i] != goal[i]}
        tables = self.pending_grasps(arr, o)
        free = [b for b in range(len(core.ws.scene.placements))
                if b not in arr and b != goal[o] and core.reach.movable(o, arr, b)]
        blocks = {b: sum(int(t[:, b].sum()) for t in tables) + 2 * (b in pending_goals) for b in free}
        top = sorted(free, key=lambda b: (blocks[b], b))[:4]
        lik = {b: transfer_estimate(core.ws, self.guide, core.problem.names, arr, o, b, core.reach, 2).likelihood
               for b in top}
        return [int(b) for b in sorted(top, key=lambda b: (blocks[b], -lik[b], b))]
