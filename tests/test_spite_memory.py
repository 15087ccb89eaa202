"""SPITE's memory of exact results (slrs.spite.labels).

An exact result for a roadmap edge depends only on the objects whose boxes meet the edge's
swept volume, so SPITE brings it back when the same objects stand in the same places again.
The references here are fresh exact checks (a new EdgeValidator, which knows nothing) and an
exact, uncapped roadmap search of the motion layer.
"""

from __future__ import annotations

import numpy as np
import pytest

from slrs.roadmap.lazy import EdgeValidator
from slrs.roadmap.workspace import load_workspace
from slrs.spite.labels import INVALID, UNKNOWN, VALID, Spite


@pytest.fixture(scope="module")
def ws():
    return load_workspace()


@pytest.fixture(scope="module")
def vol(ws):
    return Spite.build(ws).vol


def _fresh(ws, vol) -> Spite:
    return Spite(ws, vol, 0.0, True)


def test_an_exact_result_comes_back_when_the_same_object_stands_there_again(ws, vol):
    """Known answer from the grasp tables: an object at p blocks the approach edge of grasp g."""
    sp = _fresh(ws, vol)
    rm, gs = ws.roadmap, ws.grasps
    base = ws.scene.object_centres()
    g, p = (int(x[0]) for x in np.nonzero(gs.pick_blockers[:, :, 0]))
    e = rm.edge_of(int(rm.pregrasp_node[g]), int(rm.grasp_node[g]))
    sp.set_arrangement({"blocker": base[p]})
    blocked = np.nonzero(sp.edge_labels() == UNKNOWN)[0]
    v = EdgeValidator(ws)
    free = sp.edges_free(blocked, v)
    assert v.checks == len(blocked) and not free[blocked == e][0] and free.any()
    assert sp.edge_labels()[e] == INVALID

    far = int(np.argmax(np.linalg.norm(base - base[p], axis=1)))
    sp.update("blocker", base[far])
    assert sp.edge_labels()[e] != INVALID
    sp.update("blocker", base[p])
    assert sp.edge_labels()[e] == INVALID  # back without a check
    again = EdgeValidator(ws)
    assert np.array_equal(sp.edges_free(blocked, again), free) and again.checks == 0
    assert sp.recalled >= len(blocked)

    # another object in the same place is the same obstacle; the result stays tied to the place
    sp.set_arrangement({"other": base[p]})
    assert sp.edge_labels()[e] == INVALID


@pytest.mark.parametrize("held", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_every_answer_given_without_a_check_agrees_with_a_fresh_exact_check(ws, vol, held, seed):
    """Random arrangements of three objects, revisiting the same placements; every edge the memory
    answers without asking its validator (VALID, checked free, INVALID) is checked again from scratch."""
    rng = np.random.default_rng(seed)
    sp = _fresh(ws, vol)
    base = ws.scene.object_centres()
    places = rng.choice(len(base), size=6, replace=False)  # few placements, so arrangements recur
    answered = 0
    for _ in range(14):
        arr = rng.choice(places, size=3, replace=False)
        sp.set_arrangement({f"o{i}": base[q] for i, q in enumerate(arr)})
        lab = sp.edge_labels(held)
        cand = np.nonzero(lab != VALID)[0]
        if not len(cand):
            continue
        ask = rng.choice(cand, size=min(40, len(cand)), replace=False)
        counting = EdgeValidator(ws)
        got = sp.edges_free(ask, counting, held)
        known = lab[ask] == INVALID
        if counting.checks < len(ask) or known.any():
            objects = list(sp.placed.values())
            truth = EdgeValidator(ws).edges_free(ask, objects, held)
            assert np.array_equal(got, truth)
            answered += len(ask) - counting.checks
    assert answered > 0  # the memory answered some (else this test checked nothing)
