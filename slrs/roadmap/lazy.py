"""The one lazy-validation loop over a roadmap, and the edge validator it calls.

Lazy validation (OMPL's LazyPRM; LRS's lazy roadmap; SPITE's semi-lazy
validation) trusts the roadmap until a path is proposed: find the cheapest path
under the current edge weights, exact-check the edges on it that are not yet
known free, record the results (a failed edge leaves the graph or is marked
invalid), and search again. The loop knows nothing about why an edge is known
free or how weights are made; callers pass those in:

- LRS: per-query marks (`EdgeMarks`), weights = edge lengths, a failed edge removed;
- sLRS: SPITE's labels, weights = lengths with unknown edges penalised, a failed
  edge marked INVALID until the object that blocked it moves.

`EdgeValidator` does the checks (continuous-time, with the safety margin) and counts them, as OMPL's motion
validators count theirs: a solver's "motion validations" are its validator's count.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise
from typing import Protocol

import numpy as np

from slrs.geometry.shapes import Placed
from slrs.roadmap.graph import Roadmap
from slrs.validity.collision import Held, Objects, held_or_none
from slrs.validity.continuous import MotionChecker


class RoadmapSpace(Protocol):
    """What lazy validation needs of a workspace (slrs.workspace.Workspace is one): the roadmap, how the
    first shape's grasps hold their object, and the continuous-time motion checker."""

    @property
    def roadmap(self) -> Roadmap: ...

    @property
    def held(self) -> Held: ...

    @property
    def motion(self) -> MotionChecker: ...


@dataclass
class LazyPath:
    """What one lazy validation found and what it cost."""

    nodes: list[int] | None  # a path whose every edge is known free, or None if none is left
    searches: int  # roadmap searches run (the exact checks are counted by the checker)


def path_edges(roadmap: Roadmap, nodes: list[int]) -> np.ndarray:
    """Edge rows (K,) along a node path of K + 1 nodes."""
    return np.array([roadmap.edge_of(u, v) for u, v in pairwise(nodes)], dtype=int)


def lazy_shortest_path(roadmap: Roadmap, a: int, b: int, *,
                       weights: Callable[[], np.ndarray],
                       known_free: Callable[[], np.ndarray],
                       check: Callable[[np.ndarray], np.ndarray],
                       record: Callable[[np.ndarray, np.ndarray], None],
                       max_searches: int | None = None,
                       search_until_known: bool = False,
                       before_search: Callable[[], None] | None = None) -> LazyPath:
    """Lazily validated cheapest path a -> b.

    weights() -> (E,) edge costs, inf for edges known to collide; known_free() -> (E,) bool;
    check(edges) -> bool per edge (exact); record(edges, free) stores the results so that the
    next weights()/known_free() reflect them. Both callables are re-read before every search.

    Each search's path has its not-yet-known edges checked, so an edge is checked at most
    once as long as `record` marks the free ones known and gives the failed ones infinite weight.
    The loop ends when a path has no unknown edge left, when all of them were just checked free
    (unless `search_until_known`: then it searches again, because weights that depend on the
    marks may now prefer another path), when no path is left, or after `max_searches`.
    `before_search` runs before every search (a deadline check may raise from it).
    """
    searches = 0
    while max_searches is None or searches < max_searches:
        if before_search is not None:
            before_search()
        searches += 1
        nodes = roadmap.shortest_path(a, b, weights())
        if nodes is None:
            return LazyPath(None, searches)
        edges = path_edges(roadmap, nodes)
        todo = edges[~known_free()[edges]]
        if len(todo) == 0:
            return LazyPath(nodes, searches)
        free = np.asarray(check(todo), dtype=bool)
        record(todo, free)
        if free.all() and not search_until_known:
            return LazyPath(nodes, searches)
    return LazyPath(None, searches)


@dataclass
class EdgeMarks:
    """Per-query marks over a fixed roadmap: edges checked free, and weights with failed edges removed."""

    weights: np.ndarray  # (E,) edge lengths; inf once an edge failed its check
    known: np.ndarray  # (E,) bool: checked free

    @classmethod
    def fresh(cls, lengths: np.ndarray) -> EdgeMarks:
        return cls(np.array(lengths, dtype=float), np.zeros(len(lengths), dtype=bool))

    def record(self, edges: np.ndarray, free: np.ndarray) -> None:
        self.known[edges[free]] = True
        self.weights[edges[~free]] = np.inf


UNCHECKED, FREE, NOT_FREE = 0, 1, 2  # per (edge, obstacle) results an EdgeValidator remembers
SWEEP_CACHE_EDGES = 60_000  # edges whose sweep boxes ws.motion keeps per way of holding (~3 kB each)


def _object_key(o: Placed) -> tuple:
    return (o.shape, o.pose.tobytes())


class EdgeValidator:
    """Continuous-time checks of roadmap edges (ws.motion: the whole straight motion keeps the scene's
    safety margin) against movable objects, counting every edge asked about.

    With `held` (True: ws.held, or how the arm holds the carried object) the carried object is
    checked against everything, because the roadmap was validated without it; without, only the
    objects are checked, because roadmap edges are already known free of the statics and of the
    arm itself. Objects are placed shapes (or centres of the scene's first shape).

    Freedom is a conjunction over obstacles, and the answer for one (edge, way of holding, placed
    object) never changes, so each is decided once and remembered: per object for this validator
    (one solver run), and for the held object against the statics and the arm in the workspace
    (ws.motion.static_results), shared by every run on it. `checks` still counts every edge asked
    about (the solver's "motion validations"); `computed` counts (edge, obstacle) checks run.
    """

    def __init__(self, ws: RoadmapSpace) -> None:
        self.ws = ws
        self.checks = 0  # edges asked about so far
        self.computed = 0  # (edge, obstacle group) pairs actually checked
        self._results: dict[tuple, np.ndarray] = {}  # (hold key, object key) -> (E,) int8

    def pairs_free(self, pairs: np.ndarray, objects: Objects, held: bool | Held) -> np.ndarray:
        """bool (K,) for straight edges between roadmap node pairs (K, 2)."""
        pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        if len(pairs) == 0:
            return np.ones(0, dtype=bool)
        self.checks += len(pairs)
        rm = self.ws.roadmap
        rows = np.array([rm.edge_index.get((int(min(a, b)), int(max(a, b))), -1) for a, b in pairs], dtype=np.int64)
        return self._free(pairs, rows, objects, held)

    def edges_free(self, edges: np.ndarray, objects: Objects, held: bool | Held) -> np.ndarray:
        """bool (K,) for roadmap edge rows (K,)."""
        edges = np.asarray(edges, dtype=np.int64).reshape(-1)
        if len(edges) == 0:
            return np.ones(0, dtype=bool)
        self.checks += len(edges)
        return self._free(self.ws.roadmap.edges[edges], edges, objects, held)

    def _free(self, pairs: np.ndarray, rows: np.ndarray, objects: Objects, held: bool | Held) -> np.ndarray:
        ws = self.ws
        h = held_or_none(held, ws.held)
        Q = ws.roadmap.nodes
        ok = np.ones(len(pairs), dtype=bool)
        other = np.nonzero(rows < 0)[0]
        if len(other):  # not a roadmap edge: nothing is known about it, check everything at once
            self.computed += len(other)
            ok[other] = ws.motion.segments_free(Q[pairs[other, 0]], Q[pairs[other, 1]], objects, h,
                                                check_self=h is not None, check_static=h is not None)
        edge = np.nonzero(rows >= 0)[0]
        if len(edge) == 0:
            return ok
        # The arm of a roadmap edge is known free of the statics and itself; what is left, each part once:
        # the arm against each object, and (carrying) the held object against the statics and the arm, and
        # against each object. Remembered answers first (a remembered failure settles an edge), then the
        # checks still needed, batched: one call for the held object against the statics, one for the arm
        # against every (edge, object) left, one for the held object against every (edge, object) left.
        r = rows[edge]
        objs = ws.motion.as_placed(objects)
        hkey = None if h is None else (h.shape, h.tool_T_object.tobytes())
        static = self._store(ws.motion.static_results, hkey) if h is not None else None
        arm = [self._store(self._results, (None, _object_key(o))) for o in objs]
        carry = [self._store(self._results, (hkey, _object_key(o))) for o in objs] if h is not None else []
        sub = np.ones(len(edge), dtype=bool)
        for store in ([static] if static is not None else []) + arm + carry:
            sub &= store[r] != NOT_FREE
        if static is not None:
            todo = np.nonzero(sub & (static[r] == UNCHECKED))[0]
            if len(todo):
                self.computed += len(todo)
                e = edge[todo]
                free = ws.motion.segments_free(Q[pairs[e, 0]], Q[pairs[e, 1]], None, h, held_only=True)
                static[r[todo]] = np.where(free, FREE, NOT_FREE)
                sub[todo[~free]] = False
        for stores, hh in ((arm, None), (carry, h)):
            if not stores:
                continue
            at, which = [], []
            for k, store in enumerate(stores):
                todo = np.nonzero(sub & (store[r] == UNCHECKED))[0]
                if len(todo):  # an object clear of the edge's sweep boxes: free, no check needed
                    near = self._sweep_meets(r[todo], hh, hh is not None, objs[k])
                    store[r[todo[~near]]] = FREE
                    at.append(todo[near])
                    which.append(np.full(int(near.sum()), k))
            if not at or not sum(len(a) for a in at):
                continue
            todo, w = np.concatenate(at), np.concatenate(which)
            self.computed += len(todo)
            e = edge[todo]
            free = ws.motion.segments_free(Q[pairs[e, 0]], Q[pairs[e, 1]], objs, hh, check_self=False,
                                           check_static=False, held_only=hh is not None, which=w)
            for k in np.unique(w):
                mine = w == k
                stores[k][r[todo[mine]]] = np.where(free[mine], FREE, NOT_FREE)
            sub[todo[~free]] = False
        ok[edge] = sub
        return ok

    def _sweep_meets(self, rows: np.ndarray, held: Held | None, held_only: bool, obj: Placed) -> np.ndarray:
        """bool per roadmap edge row: does the object's box, grown by the margin, meet the edge's sweep boxes
        (MotionChecker.sweep_boxes, computed once per edge and way of holding, kept in ws.motion)?"""
        motion = self.ws.motion
        key = (None if held is None else (held.shape, held.tool_T_object.tobytes()), held_only)
        kept = motion.sweep_cache.setdefault(key, {})
        missing = np.unique([int(e) for e in rows if int(e) not in kept])
        if len(missing):
            if len(kept) + len(missing) > SWEEP_CACHE_EDGES:
                kept.clear()
            E = self.ws.roadmap.edges[missing]
            Q = self.ws.roadmap.nodes
            boxes, owner = motion.sweep_boxes(Q[E[:, 0]], Q[E[:, 1]], held, held_only)
            # float32, rounded outwards: half the memory, never smaller
            lo = (boxes[:, 0] - 1e-6).astype(np.float32)
            hi = (boxes[:, 1] + 1e-6).astype(np.float32)
            cut = np.searchsorted(owner, np.arange(len(missing) + 1))
            for k, e in enumerate(missing):
                kept[int(e)] = (lo[cut[k]:cut[k + 1]], hi[cut[k]:cut[k + 1]])
        box = obj.aabb()
        olo, ohi = box[0] - motion.margin, box[1] + motion.margin
        out = np.empty(len(rows), dtype=bool)
        for k, e in enumerate(rows):
            lo, hi = kept[int(e)]
            out[k] = bool(np.any(np.all((lo <= ohi) & (hi >= olo), axis=1)))
        return out

    def _store(self, results: dict, key: tuple | None) -> np.ndarray:
        store = results.get(key)
        if store is None:
            store = results[key] = np.zeros(len(self.ws.roadmap.edges), np.int8)
        return store
