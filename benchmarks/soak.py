"""The full workbench soak: 5 browser tabs, 1,000 drags (4 tabs dragging at once through viser's
client) while the fifth clicks Step, Run to end and Reset; see tests/app/soak.py (tests/app/test_app_soak.py runs 150).

    python benchmarks/soak.py [--drags 1000] [--tabs 5] [--objects 5] [--pause-ms 4] [--json]

Prints how long the drags took, how long after the server went quiet every tab showed the server's state
(it should be under a second), and the checks: server tracebacks, overlapping objects, objects sharing a
placement or left between placements, tabs that differ from the server. Exit status 1 if a check fails.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

import viser
from playwright.sync_api import sync_playwright

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from slrs_app.workbench import Workbench  # noqa: E402

from slrs.spite.labels import Spite  # noqa: E402
from slrs.workspace import load_workspace  # noqa: E402
from tests.app.browser import launch_browser, server_url  # noqa: E402
from tests.app.soak import run_soak  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drags", type=int, default=1000)
    ap.add_argument("--tabs", type=int, default=5)
    ap.add_argument("--objects", type=int, default=5, help="objects on shelf_3x6 (it has 3; more are added)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--pause-ms", type=int, default=4, help="pause after each drag message in a tab (ms)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    ws = load_workspace()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        bench = Workbench(server, ws, Spite.build(ws))
        while len(bench.editor.layout.names) < args.objects:
            bench.editor.add_object()
        with sync_playwright() as pw:
            browser = launch_browser(pw)
            r = run_soak(bench, browser, server_url(server), tabs=args.tabs, drags=args.drags, seed=args.seed,
                         pause_ms=args.pause_ms)
            browser.close()
    finally:
        server.stop()
    ok = not (r.tracebacks or r.overlaps or r.shared_placements or r.mismatches or r.off_grid)
    if args.json:
        print(json.dumps({**asdict(r), "ok": ok}))
    else:
        print(f"{r.drags} drags from {r.tabs - 1} tabs in {r.seconds:.1f} s, solver clicks {r.solver_clicks}; "
              f"{r.drops_processed} drag events processed; the server was quiet {r.drain_s:.1f} s after the last drag")
        print(f"every tab showed the server's state {r.converge_s:.2f} s after the server went quiet (target < 1 s)")
        print(f"tracebacks {len(r.tracebacks)}, overlaps {r.overlaps}, shared placements {r.shared_placements}, "
              f"off the grid {r.off_grid}, tab mismatches {len(r.mismatches)}: {'OK' if ok else 'FAILED'}")
        for t in r.nudged:
            print("   pose records right but not drawn until marked again:", t)
        for t in r.tracebacks[:3] + r.mismatches[:5]:
            print("  ", t.strip().splitlines()[-1])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
