"""The one lazy-validation loop, on a hand-made roadmap whose answers are known."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from slrs.roadmap.graph import Roadmap
from slrs.roadmap.lazy import EdgeMarks, lazy_shortest_path

#   0 --- 1 --- 2 --- 4        the straight line 0-1-2-4 is the shortest path (length 3);
#         |           |        1-3-4 is the detour around edge 2-4 (0-1-3-4: length 1 + 1 + 2.24).
#         3 -----------
NODES = np.array([[0, 0], [1, 0], [2, 0], [1, -1], [3, 0]], dtype=float)
EDGES = np.array([[0, 1], [1, 2], [2, 4], [1, 3], [3, 4]])


def _roadmap() -> Roadmap:
    n = len(NODES)
    return Roadmap(NODES, EDGES, np.zeros(n, int), np.zeros(0, int), np.zeros(0, int), 0, 0.1)


class Checker:
    """An exact checker with a fixed answer per edge, recording every edge it is asked about."""

    def __init__(self, rm: Roadmap, colliding: list[tuple[int, int]]) -> None:
        self.bad = {rm.edge_of(a, b) for a, b in colliding}
        self.asked: Counter[int] = Counter()

    def __call__(self, edges: np.ndarray) -> np.ndarray:
        self.asked.update(int(e) for e in edges)
        return np.array([int(e) not in self.bad for e in edges], dtype=bool)


def _run(rm: Roadmap, checker: Checker, **kw):
    marks = EdgeMarks.fresh(rm.lengths)
    res = lazy_shortest_path(rm, 0, 4, weights=lambda: marks.weights, known_free=lambda: marks.known,
                             check=checker, record=marks.record, **kw)
    return res, marks


def test_a_failing_edge_forces_the_detour_and_no_edge_is_checked_twice() -> None:
    rm = _roadmap()
    checker = Checker(rm, [(2, 4)])
    res, marks = _run(rm, checker)
    assert res.nodes == [0, 1, 3, 4] and res.searches == 2
    # 0-1 was proven free by the first search and is not asked again; 1-2 (off the detour) is not either.
    assert set(checker.asked.values()) == {1}
    assert set(checker.asked) == {rm.edge_of(*e) for e in [(0, 1), (1, 2), (2, 4), (1, 3), (3, 4)]}
    assert marks.weights[rm.edge_of(2, 4)] == np.inf and marks.known[rm.edge_of(1, 3)]


def test_a_free_path_is_checked_once_and_returned() -> None:
    rm = _roadmap()
    checker = Checker(rm, [])
    res, _ = _run(rm, checker)
    assert res.nodes == [0, 1, 2, 4] and res.searches == 1 and sum(checker.asked.values()) == 3


def test_no_path_left_and_the_search_limit() -> None:
    rm = _roadmap()
    res, _ = _run(rm, Checker(rm, [(2, 4), (3, 4)]))
    assert res.nodes is None and res.searches == 3  # straight, detour, then nothing reaches 4
    res, _ = _run(rm, Checker(rm, [(2, 4)]), max_searches=1)
    assert res.nodes is None and res.searches == 1


def test_weights_that_follow_the_marks_are_searched_again() -> None:
    # SPITE's rule: after marks change, search again; the path ends when nothing on it is unknown.
    rm = _roadmap()
    checker = Checker(rm, [])
    res, _ = _run(rm, checker, search_until_known=True)
    assert res.nodes == [0, 1, 2, 4] and res.searches == 2 and set(checker.asked.values()) == {1}


def test_edges_known_free_beforehand_are_never_checked_and_before_search_can_stop_it() -> None:
    rm = _roadmap()
    checker = Checker(rm, [])
    marks = EdgeMarks.fresh(rm.lengths)
    marks.known[:] = True
    res = lazy_shortest_path(rm, 0, 4, weights=lambda: marks.weights, known_free=lambda: marks.known,
                             check=checker, record=marks.record)
    assert res.nodes == [0, 1, 2, 4] and not checker.asked

    class Stop(Exception):
        pass

    def stop() -> None:
        raise Stop

    with pytest.raises(Stop):
        lazy_shortest_path(rm, 0, 4, weights=lambda: marks.weights, known_free=lambda: marks.known,
                           check=checker, record=marks.record, before_search=stop)
