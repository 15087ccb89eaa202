"""Workbench consistency under load, in real headless Chromium: 5 tabs, 4 of them dragging objects at once (through
viser's client, see tests/app/soak.py) while the fifth clicks Step, Run to end and Reset.

The full soak (1,000 drags) is benchmarks/soak.py; this one runs 150, enough to interleave drops, refused drops,
solver steps and resets many times. It ends with no server exception, no two objects overlapping or sharing a
placement, and every tab (and one opened afterwards) showing each object where the server has it.
"""

from __future__ import annotations

import pytest
from playwright.sync_api import Browser
from slrs_app.workbench import Workbench

from tests.app.browser import server_url
from tests.app.soak import run_soak

pytestmark = pytest.mark.browser


def test_five_tabs_dragging_and_solving_end_consistent(fresh_bench: Workbench, browser: Browser) -> None:
    bench = fresh_bench
    bench.editor.add_object()  # five objects: more drops land near or on another one
    bench.editor.add_object()
    # 20 ms between drag messages (a drag of 3 updates in 80 ms, still faster than a hand): the drags then last
    # long enough that solver clicks land among them even when the server keeps up with every drop.
    r = run_soak(bench, browser, server_url(bench.server), tabs=5, drags=150, pause_ms=20)
    assert r.tracebacks == [], r.tracebacks[:3]
    assert r.overlaps == [] and r.shared_placements == [], (r.overlaps, r.shared_placements)
    assert r.mismatches == [], (r.mismatches[:10], r.nudged)
    assert r.off_grid == [], r.off_grid  # every drop landed on a placement (free placement is off)
    assert r.drags == 150 and r.drops_processed >= 150  # every drag's end was processed (updates add more)
    assert min(r.solver_clicks.values()) >= 1 and r.clicks_while_dragging >= 1, (r.solver_clicks,
                                                                                r.clicks_while_dragging)
