"""sLRS's action weight (Markowicz et al., II.C): how likely the moved object's transfer is free.

For moving object o from its placement to placement `to`, SPITE holds the other
objects (o is in the gripper), and the cheapest roadmap path between a free pick
grasp's pre-grasp and a free place grasp's pre-grasp is estimated for the first
few grasp pairs (earliest grasps first; only pairs that hold o the same way, with
o held as the pick grasp holds it). The best one, by its share of VALID
edges, is the transfer path; the action weighs 1 / that share. The solver weighs
actions with it and the workbench highlights the same path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.motion import arrange_spite
from slrs.roadmap.workspace import Workspace

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

MAX_PAIRS = 6  # (pick, place) grasp pairs whose transfer paths SPITE estimates per action


@dataclass(frozen=True)
class TransferEstimate:
    """The transfer path sLRS's weighting uses, and how much of it SPITE knows to be free."""

    likelihood: float  # VALID edges / edges on the path; 0.0 if no pair has a path with a VALID edge
    nodes: tuple[int, ...] | None  # roadmap nodes, pick pre-grasp -> place pre-grasp (None with likelihood 0)
    edges: tuple[int, ...] | None  # roadmap edge rows along `nodes`
    grasps: tuple[int, int] | None  # the (pick, place) grasp pair of that path

    @property
    def weight(self) -> float:
        """sLRS's action weight: 1 / likelihood (inf if nothing is known free)."""
        return 1.0 / self.likelihood if self.likelihood > 0 else float("inf")


def grasp_pairs(n: int, m: int, limit: int) -> list[tuple[int, int]]:
    """Up to `limit` index pairs of an n x m grid, earliest grasps first (i + j ascending)."""
    return sorted(((i, j) for i in range(n) for j in range(m)), key=lambda ij: (ij[0] + ij[1], ij))[:limit]


def transfer_estimate(ws: Workspace, spite: Spite, names: tuple[str, ...] | list[str], arr: Arrangement,
                      o: int, to: int, reach: Reachability | None = None,
                      max_pairs: int = MAX_PAIRS, shapes: tuple[int, ...] | list[int] | None = None) -> TransferEstimate:
    """The transfer path for moving object o (of objects `names` standing on `arr`) to placement `to`.

    `shapes` are the objects' scene shapes (default: those of `reach`, else Scene.shapes_for(names)).
    Side effect: SPITE's objects become `arr` without o (as while carrying o); a caller that
    shows its own arrangement in SPITE sets it back afterwards (Spite.set_arrangement is incremental).
    """
    if shapes is None:
        shapes = reach.shapes if reach is not None else tuple(ws.scene.shapes_for(list(names)))
    reach = reach if reach is not None else Reachability(ws.grasps, arr, shapes)  # the goal is not used here
    picks = reach.object_grasps(o, arr[o], arr)
    places = reach.object_grasps(o, to, arr, carrying=True)
    arrange_spite(ws, spite, names, arr, o, shapes)
    rm, grasps = ws.roadmap, ws.grasps
    best = TransferEstimate(0.0, None, None, None)
    pairs = [(i, j) for i, j in grasp_pairs(len(picks), len(places), len(picks) * len(places))
             if grasps.held_key(int(picks[i])) == grasps.held_key(int(places[j]))][:max_pairs]
    for i, j in pairs:
        g, g2 = int(picks[i]), int(places[j])
        est = spite.best_path(int(rm.pregrasp_node[g]), int(rm.pregrasp_node[g2]), held=ws.held_of(g))
        if est is not None and est.likelihood > best.likelihood:
            best = TransferEstimate(float(est.likelihood), tuple(int(x) for x in est.nodes),
                                    tuple(int(e) for e in est.edges), (g, g2))
        if best.likelihood >= 1.0:
            break
    return best
