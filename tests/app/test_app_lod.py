"""The roadmap's level of detail (no browser): at most `max_drawn` segments, the most relevant edges first (the
selected object's blocked edges, then invalid, unknown, valid; nearest the selected object within a label), and a
note saying how many are drawn of how many."""

from __future__ import annotations

import numpy as np
import viser
from slrs_app.views.roadmap import RoadmapView
from slrs_app.workbench import Workbench

from slrs import INVALID, UNKNOWN, VALID
from slrs.drawing import blocked_edges


def drawn_edges(rv: RoadmapView) -> set[int]:
    return set(np.unique(rv.owner[rv.drawn_rows()]).tolist())


def test_at_most_max_drawn_segments_the_most_relevant_edges_first(bench: Workbench) -> None:
    ws = bench.editor.ws
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)  # its own: the names are the workbench's
    try:
        lod_policy(RoadmapView(server, ws, max_drawn=3000), len(ws.roadmap.edges))
    finally:
        server.stop()


def lod_policy(rv: RoadmapView, E: int) -> None:
    rng = np.random.default_rng(1)
    labels = rng.choice([VALID, UNKNOWN, INVALID], size=E, p=[0.8, 0.15, 0.05]).astype(np.int8)
    rv.shown = {VALID: True, UNKNOWN: True, INVALID: True}
    first = rng.choice(np.flatnonzero(labels == VALID), 50, replace=False)
    rv.first = first
    rv.focus = np.array([0.6, 0.0, 0.3])
    rv.set_labels(labels)
    rows = rv.drawn_rows()
    assert 2900 <= len(rows) <= 3000 and len(rv.edges.points) == len(rows)
    drawn = drawn_edges(rv)
    assert rv.lod_counts == (len(drawn), E) and rv.lod_active
    # Whole edges only: every segment of a drawn edge is drawn.
    assert len(rows) == int(np.isin(rv.owner, list(drawn)).sum())
    assert set(first.tolist()) <= drawn  # the selected object's edges, valid or not, come first
    others = np.setdiff1d(np.arange(E), first)
    inv, unk, val = (set(others[labels[others] == k].tolist()) for k in (INVALID, UNKNOWN, VALID))
    assert inv <= drawn  # 5% invalid fit entirely, and come before the unknown ones
    part = unk & drawn
    assert 0 < len(part) < len(unk) and not (val & drawn)  # the budget runs out among the unknown edges
    # Among the unknown edges, those drawn are the ones nearest the selected object.
    mid = {e: np.linalg.norm(rv.points[rv.owner == e].mean(axis=0) - rv.focus) for e in unk}
    assert max(mid[e] for e in part) <= min(mid[e] for e in unk - part) + 0.02
    note = rv.lod_note()
    assert f"drawing {len(drawn):,} of {E:,} edges" in note and "nearest the selected object" in note
    # Off (no limit): everything the labels select, and no note.
    rv.max_drawn = None
    rv.set_labels(labels)
    assert len(rv.edges.points) == rv.segment_count and rv.lod_note() == "" and not rv.lod_active


def test_the_workbench_puts_the_selected_objects_edges_first_and_says_so(bench: Workbench) -> None:
    rv, tab = bench.roadmap_view, bench.roadmap_tab
    assert tab.lod_md is not None
    assert tab.lod_md.content == ""  # the default roadmap fits: everything is drawn, no note
    assert tab.max_drawn is not None
    tab.max_drawn.value = 1500  # the Roadmap tab's budget
    try:
        assert rv.max_drawn == 1500
        bench.editor.select("red")
        bench.labels_changed(bench.editor.spite.edge_labels())
        red = blocked_edges(bench.editor.spite, "red")
        assert rv.first is not None and set(rv.first.tolist()) == set(red.tolist())
        assert rv.focus is not None and np.allclose(rv.focus, bench.editor.layout.centres["red"])
        drawn = drawn_edges(rv)
        assert len(np.asarray(rv.edges.points)) <= 1500 and rv.lod_active
        red_set = set(red.tolist())
        if int(np.isin(rv.owner, red).sum()) <= 1500:
            assert red_set <= drawn  # all of red's edges fit: all drawn, then the nearest others
        else:
            assert drawn <= red_set
        assert tab.lod_md.content.startswith(f"_drawing {len(drawn):,} of ")
    finally:
        tab.max_drawn.value = 40_000
    assert tab.lod_md.content == ""


def test_fast_rendering_swaps_the_environment_lighting_for_two_plain_lights(bench: Workbench) -> None:
    tab, scene = bench.scene_tab, bench.server.scene
    assert tab.fast is not None and not tab.fast.value and not bench.scene_view.fast  # default roadmap: not dense
    tab.fast.value = True
    try:
        assert bench.scene_view.fast
        assert all(scene.get_handle_by_name(n) is not None for n in ("/lights/sky", "/lights/key"))
    finally:
        tab.fast.value = False
    assert not bench.scene_view.fast and scene.get_handle_by_name("/lights/key") is None
