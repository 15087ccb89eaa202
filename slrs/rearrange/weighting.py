"""sLRS's action weight (Markowicz et al., II.C): how likely the moved object's transfer is free.

For moving object o from its placement to placement `to`, SPITE holds the other
objects (o is in the gripper), and the cheapest roadmap path between a free pick
grasp's pre-grasp and a free place grasp's pre-grasp is estimated for the first
few grasp pairs (earliest grasps first; only pairs that hold o the same way, with
o held as the pick grasp holds it). The best one, by its share of edges no object
can block (`object_free_share`), is the transfer path; the action weighs 1 / that
share. The solver weighs actions with it and the workbench highlights the same path.

The share is the paper's "known valid edges / edges", with SPITE's labels taken
against the objects: an edge SPITE leaves UNKNOWN only because the held object
may meet the shelf (volumes.held_static, arrangement-independent) counts as free
here. SPITE settles nearly all of those at build time with the continuous-time
checker (the held object rides 2 mm above the board, inside its per-sample motion
bound), so this matters only where several ways of holding disagree; counting them
as unknown once made every transfer's likelihood 0 and sLRS's bias blind.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.motion import arrange_spite
from slrs.spite.held_static import STATIC_HIT
from slrs.spite.labels import INVALID, VALID
from slrs.validity.collision import Held
from slrs.workspace import Workspace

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


def object_blocked(spite: Spite, held: bool) -> np.ndarray:
    """(E + N,) bool: elements some object in SPITE meets (by arm boxes, and by held-object boxes if `held`)."""
    out = np.zeros(spite.E + spite.N, bool)
    for name in spite.placed:
        arm, by_held = spite.blocked(name)
        out[arm] = True
        if held:
            out[by_held] = True
    return out


def object_free_share(spite: Spite, edges: tuple[int, ...] | list[int], held: bool | Held = False,
                      blocked: np.ndarray | None = None) -> float:
    """Share of `edges` that no object in SPITE can block and that are not known to collide: VALID, or
    UNKNOWN only because of the held object against the shelf (see the module doc). 1.0 for no edges.
    `blocked` is object_blocked(spite, held) when the caller has it."""
    if len(edges) == 0:
        return 1.0
    e = np.asarray(edges, dtype=int)
    lab = spite.edge_labels(held)[e]
    if blocked is None:
        blocked = object_blocked(spite, held is not False)
    free = (lab == VALID) | ((lab != INVALID) & ~blocked[e])
    return float(np.mean(free))


def grasp_pairs(n: int, m: int, limit: int) -> list[tuple[int, int]]:
    """Up to `limit` index pairs of an n x m grid, earliest grasps first (i + j ascending)."""
    return sorted(((i, j) for i in range(n) for j in range(m)), key=lambda ij: (ij[0] + ij[1], ij))[:limit]


def transfer_estimate(ws: Workspace, spite: Spite, names: tuple[str, ...] | list[str], arr: Arrangement,
                      o: int, to: int, reach: Reachability | None = None,
                      max_pairs: int = MAX_PAIRS, shapes: tuple[int, ...] | list[int] | None = None,
                      any_path: bool = False) -> TransferEstimate:
    """The transfer path for moving object o (of objects `names` standing on `arr`) to placement `to`.

    `shapes` are the objects' scene shapes (default: those of `reach`, else Scene.shapes_for(names)).
    With `any_path`, a path none of whose edges is known free still counts (the first one found, at
    likelihood 0) when no pair has a better one, so a caller showing the path has one to show; the
    likelihood, weight and any path with a known-free edge are the same either way.

    Side effect: SPITE's objects become `arr` without o (as while carrying o); a caller that
    shows its own arrangement in SPITE sets it back afterwards (Spite.set_arrangement is incremental).
    """
    if shapes is None:
        shapes = reach.shapes if reach is not None else tuple(ws.scene.shapes_for(list(names)))
    reach = reach if reach is not None else Reachability(ws.grasps, arr, tuple(shapes))  # the goal is not used here
    picks = reach.object_grasps(o, arr[o], arr)
    places = reach.object_grasps(o, to, arr, carrying=True)
    arrange_spite(ws, spite, names, arr, o, shapes)
    rm, grasps = ws.roadmap, ws.grasps
    best = TransferEstimate(0.0, None, None, None)
    pairs = [(i, j) for i, j in grasp_pairs(len(picks), len(places), len(picks) * len(places))
             if grasps.held_key(int(picks[i])) == grasps.held_key(int(places[j]))][:max_pairs]
    blocked = object_blocked(spite, True) if pairs else None
    for i, j in pairs:
        g, g2 = int(picks[i]), int(places[j])
        held = ws.held_of(g)
        est = spite.best_path(int(rm.pregrasp_node[g]), int(rm.pregrasp_node[g2]), held=held)
        if est is None:
            continue
        lik = object_free_share(spite, est.edges, held, blocked)
        if lik > best.likelihood or (any_path and best.nodes is None):
            best = TransferEstimate(lik, tuple(int(x) for x in est.nodes), tuple(int(e) for e in est.edges), (g, g2))
        if best.likelihood >= 1.0:
            break
    return best


def action_estimate(ws: Workspace, spite: Spite, names: tuple[str, ...] | list[str], arr: Arrangement,
                    o: int, to: int, robot: int, reach: Reachability | None = None,
                    max_pairs: int = MAX_PAIRS, shapes: tuple[int, ...] | list[int] | None = None) -> TransferEstimate:
    """Like `transfer_estimate`, but the likelihood covers everything motion validation will check for
    the action: the transit from roadmap node `robot` to the pick pre-grasp, the pick approach, the
    transfer and the place approach (the share of VALID edges over all of them).

    For the "grasp" reachability mode, where the reachability tables no longer vouch for the
    approaches. SPITE holds the other objects throughout (the moved object's own placement is left
    out: its grasps are made to reach into it). `nodes` and `edges` stay the transfer path's.
    """
    est = transfer_estimate(ws, spite, names, arr, o, to, reach, max_pairs, shapes)
    if est.grasps is None or est.edges is None:
        return est
    rm = ws.roadmap
    g, g2 = est.grasps
    held = ws.held_of(g)
    transit = spite.best_path(int(robot), int(rm.pregrasp_node[g]), held=False)
    if transit is None:
        return TransferEstimate(0.0, est.nodes, est.edges, est.grasps)
    # SPITE now holds the others (o carried); the empty arm's edges are checked against them too
    carrying = list(est.edges) + [rm.edge_of(int(rm.grasp_node[g2]), int(rm.pregrasp_node[g2]))]
    empty = list(transit.edges) + [rm.edge_of(int(rm.grasp_node[g]), int(rm.pregrasp_node[g]))]
    n_c, n_e = len(carrying), len(empty)
    free = object_free_share(spite, carrying, held) * n_c + object_free_share(spite, empty, False) * n_e
    share = free / (n_c + n_e)
    return TransferEstimate(share, est.nodes, est.edges, est.grasps)


def known_to_fail(ws: Workspace, spite: Spite, names: tuple[str, ...] | list[str], arr: Arrangement,
                  o: int, to: int, robot: int | None, reach: Reachability,
                  shapes: tuple[int, ...] | list[int] | None = None) -> bool:
    """Does SPITE already know that moving object o to placement `to` has no roadmap motion?

    True only if every free pick grasp is cut off, by edges SPITE knows to collide (INVALID:
    found colliding by an exact check with the same objects in the way, or the held object
    against the shelf): its transit from roadmap node `robot` (skipped when None: the arm's node
    is not known yet) or its approach, or else every transfer to a free place grasp that holds
    o the same way (the retreat from the pick, the roadmap path, the place approach). The
    motion layer searches the same roadmap against the same objects, so it would fail too,
    whichever grasps it tries in whatever order; a sufficient condition, never a guess.

    Side effect: SPITE's objects are left as `arr` without o (see transfer_estimate).
    """
    shapes = reach.shapes if shapes is None else shapes
    picks = reach.object_grasps(o, arr[o], arr)
    places = reach.object_grasps(o, to, arr, carrying=True)
    if len(picks) == 0 or len(places) == 0:
        return True
    rm, grasps = ws.roadmap, ws.grasps
    open_picks = [int(g) for g in picks]
    if robot is not None:
        arrange_spite(ws, spite, names, arr, None, shapes)
        empty = spite.edge_labels(False)
        open_picks = [g for g in open_picks
                      if empty[rm.edge_of(int(rm.pregrasp_node[g]), int(rm.grasp_node[g]))] != INVALID
                      and spite.best_path(int(robot), int(rm.pregrasp_node[g]), held=False) is not None]
        if not open_picks:
            return True
    arrange_spite(ws, spite, names, arr, o, shapes)
    for g in open_picks:
        held = ws.held_of(g)
        lab = spite.edge_labels(held)
        pre = int(rm.pregrasp_node[g])
        if lab[rm.edge_of(int(rm.grasp_node[g]), pre)] == INVALID:
            continue
        same = grasps.same_hold(g)
        for g2 in places:
            g2 = int(g2)
            if not same[g2]:
                continue
            pre2 = int(rm.pregrasp_node[g2])
            if lab[rm.edge_of(pre2, int(rm.grasp_node[g2]))] == INVALID:
                continue
            if spite.best_path(pre, pre2, held=held) is not None:
                return False
    return True


class FixedPathEstimator:
    """Cheap sLRS weights for searches that weigh far more moves than LRS's tree (the "buffers" strategy).

    `transfer_estimate` moves SPITE's objects and searches the relabelled roadmap for every
    move (tens of milliseconds). Here the transfer path of a (pick, place) grasp pair is the
    shortest roadmap path without objects, found once and cached, and its likelihood is the
    share of its edges that no object standing elsewhere meets (SPITE's swept volumes against
    each placement's cylinder box, tabulated once per placement) and whose held-cylinder boxes
    do not hit the shelf. Same labels as SPITE's for that path; only the path is not re-searched.
    Objects are taken as the scene's first shape (exact for the one-shape scenes).
    """

    def __init__(self, ws: Workspace, spite: Spite, reach: Reachability) -> None:
        self.ws, self.reach = ws, reach
        E = len(ws.roadmap.edges)
        centres = ws.scene.object_centres()
        self.blocks = np.zeros((len(centres), E), dtype=bool)  # placement -> edges an object there meets
        for p, c in enumerate(centres):
            blk = spite.blocked_by_box(ws.scene.cylinder.aabb_at(c))
            for part in (blk.arm, blk.held):
                part = part[part < E]
                self.blocks[p, part] = True
        # only held-object-vs-shelf collisions count (not "close to the shelf": see the module doc)
        self.static = np.asarray(spite.vol.held_static[:E]) == STATIC_HIT
        self._paths: dict[tuple[int, int], tuple[tuple[int, ...], tuple[int, ...]] | None] = {}

    def _path(self, g: int, g2: int) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
        if (g, g2) not in self._paths:
            rm = self.ws.roadmap
            nodes = rm.shortest_path(int(rm.pregrasp_node[g]), int(rm.pregrasp_node[g2]), rm.lengths)
            self._paths[(g, g2)] = None if nodes is None else (
                tuple(int(x) for x in nodes), tuple(rm.edge_of(u, v) for u, v in zip(nodes[:-1], nodes[1:])))
        return self._paths[(g, g2)]

    def estimate(self, arr: Arrangement, o: int, to: int) -> TransferEstimate:
        others = [p for j, p in enumerate(arr) if j != o]
        picks = self.reach.object_grasps(o, arr[o], arr)
        places = self.reach.object_grasps(o, to, arr, carrying=True)
        grasps = self.ws.grasps
        pair = next(((int(g), int(g2)) for g in picks for g2 in places
                     if grasps.held_key(int(g)) == grasps.held_key(int(g2))), None)
        if pair is None:
            return TransferEstimate(0.0, None, None, None)
        g, g2 = pair
        found = self._path(g, g2)
        if found is None:
            return TransferEstimate(0.0, None, None, None)
        nodes, edges = found
        if not edges:
            return TransferEstimate(1.0, nodes, edges, (g, g2))
        blocked = self.static[list(edges)] | self.blocks[others][:, list(edges)].any(axis=0)
        return TransferEstimate(float(np.mean(~blocked)), nodes, edges, (g, g2))
