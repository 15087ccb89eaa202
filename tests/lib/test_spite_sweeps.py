"""SPITE made visible (slrs.spite.sweeps): an edge's swept boxes and the objects that make it UNKNOWN, checked
against SPITE's own labels and, box by box, against fcl (an independent box-box test)."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from slrs import UNKNOWN, SlrsError, Spite
from slrs.drawing import blocked_edges, edge_sweep


def fcl_box_meets(c: np.ndarray, R: np.ndarray, h: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    a = fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform(R, c))
    b = fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform(np.eye(3), (lo + hi) / 2))
    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


@pytest.fixture(scope="module", autouse=True)
def red_and_green(ws, spite: Spite) -> None:
    """The module's SPITE with two objects placed, red and green."""
    C = ws.scene.object_centres()
    spite.set_arrangement({"red": C[3], "green": C[10]})


def test_an_unknown_edge_names_its_blockers_and_their_boxes_meet_them_by_fcl(ws, spite: Spite) -> None:
    labels = spite.edge_labels()
    unknown = np.flatnonzero(labels == UNKNOWN)
    red, green = set(blocked_edges(spite, "red")), set(blocked_edges(spite, "green"))
    assert red | green == set(unknown)  # nothing else makes edges unknown with the arm empty
    for e in unknown:  # every unknown edge shows a red box (some are blocked only within the safety margin)
        sw = edge_sweep(spite, int(e))
        assert set(sw.blockers) == {n for n, s in (("red", red), ("green", green)) if e in s}
        assert sw.hit.any() and sw.part_names[-1] == "held object" and not (sw.hit & sw.held).any()
    rng = np.random.default_rng(0)
    for e in rng.choice(unknown, 6, replace=False):
        sw = edge_sweep(spite, int(e))
        m = ws.motion.margin  # SPITE grows every object box by the safety margin: so does the check
        boxes = {n: (spite.placed[n].aabb()[0] - m, spite.placed[n].aabb()[1] + m) for n in sw.blockers}
        for i in np.flatnonzero(sw.hit):  # every red box meets a blocker (fcl agrees)
            assert any(fcl_box_meets(sw.centres[i], sw.rotations[i], sw.halves[i], *boxes[n]) for n in boxes)
        for n in sw.blockers:  # and every blocker meets some red box of the arm: the picture shows why
            assert any(fcl_box_meets(sw.centres[i], sw.rotations[i], sw.halves[i], *boxes[n])
                       for i in np.flatnonzero(sw.hit))
        assert all(n in sw.describe() for n in sw.blockers)
    free = int(np.flatnonzero(labels != UNKNOWN)[0])
    sw = edge_sweep(spite, free)
    assert sw.blockers == () and not sw.hit.any() and "no object" in sw.describe()
    with pytest.raises(SlrsError, match="not a roadmap edge"):
        edge_sweep(spite, len(labels))
