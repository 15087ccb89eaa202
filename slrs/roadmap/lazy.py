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

`EdgeValidator` does the exact checks and counts them, as OMPL's motion
validators count theirs: a solver's "motion validations" are its validator's count.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from slrs.roadmap.graph import Roadmap
from slrs.roadmap.workspace import Workspace
from slrs.validity.collision import Held, Objects, held_or_none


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


class EdgeValidator:
    """Exact checks of roadmap edges against movable objects, counting every edge checked.

    With `held` (True: ws.held, or how the arm holds the carried object) the carried object is
    checked against everything, because the roadmap was validated without it; without, only the
    objects are checked, because roadmap edges are already known free of the shelf and of the
    arm itself. Objects are placed shapes (or centres of the scene's first shape).
    """

    def __init__(self, ws: Workspace) -> None:
        self.ws = ws
        self.checks = 0  # edges checked so far

    def pairs_free(self, pairs: np.ndarray, objects: Objects, held: bool | Held) -> np.ndarray:
        """bool (K,) for straight edges between roadmap node pairs (K, 2)."""
        pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
        if len(pairs) == 0:
            return np.ones(0, dtype=bool)
        self.checks += len(pairs)
        rm = self.ws.roadmap
        Q = rm.nodes
        h = held_or_none(held, self.ws.held)
        return self.ws.checker.edges_free(Q[pairs[:, 0]], Q[pairs[:, 1]], rm.resolution, objects,
                                          h, check_self=h is not None, check_static=h is not None)

    def edges_free(self, edges: np.ndarray, objects: Objects, held: bool | Held) -> np.ndarray:
        """bool (K,) for roadmap edge rows (K,)."""
        return self.pairs_free(self.ws.roadmap.edges[np.asarray(edges, dtype=int)], objects, held)
