"""The roadmap draws what the step is about by default (app/views/roadmap.py): nothing of the start's labels at page
open, then the edges the last change of arrangement relabelled and the highlighted path's; *All edges* draws every
edge the shown labels select, as before."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import viser
from slrs_app.workbench import Workbench

from slrs.spite.labels import Spite
from slrs.workspace import Workspace


@pytest.fixture
def about_bench(ws: Workspace, spite: Spite) -> Iterator[Workbench]:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield Workbench(server, ws, spite)  # the default: only what the step is about
    finally:
        server.stop()


def _drawn_edges(bench: Workbench) -> set[int]:
    rv = bench.roadmap_view
    if not rv.edges.visible:
        return set()
    return {int(e) for e in rv.owner[rv.drawn_rows()]}


def test_the_default_view_draws_what_the_step_is_about_and_all_edges_draws_everything(about_bench) -> None:
    bench = about_bench
    rv, tab = bench.roadmap_view, bench.roadmap_tab
    assert tab.all_edges is not None and not tab.all_edges.value and not rv.all_edges
    assert _drawn_edges(bench) == set()  # page open: the start's labels are not news
    assert "what the step is about" in rv.lod_note()
    every = {int(e) for e in np.flatnonzero(np.isin(rv.labels, [k for k, v in rv.shown.items() if v]))}
    assert len(every) > 100  # the default problem leaves hundreds of edges unknown: the tangle
    # A step of a run previews another arrangement: the edges it relabelled (and only those) are drawn.
    bench.solver_tab.algorithm.value = "lrs"
    s = bench.session
    for _ in range(6):
        s.step()
    before = rv.labels.copy()
    k = next(i for i in range(len(s.timeline)) if s.timeline.steps[i].shown not in (None, 0))
    bench.show_step(k)
    changed = set(np.flatnonzero(rv.labels != before).tolist())
    if changed:
        want = {e for e in changed if rv.shown[int(rv.labels[e])]}
        path = set() if rv.path_edges is None else {int(e) for e in rv.path_edges if rv.shown[int(rv.labels[e])]}
        assert _drawn_edges(bench) == want | path
    # All edges: every edge of the shown labels, as before the default changed.
    tab.all_edges.value = True
    bench.roadmap_view.set_all_edges(True)
    every = {int(e) for e in np.flatnonzero(np.isin(rv.labels, [k for k, v in rv.shown.items() if v]))}
    assert _drawn_edges(bench) == every
    tab.all_edges.value = False
    bench.roadmap_view.set_all_edges(False)
    assert _drawn_edges(bench) < every
