"""Screenshots of the workbench as a projector shows it: the default scene at page open and at a step of an LRS run,
at 1280x720 and 1440x900, in headless Chromium (the docs' before / after images).

    python benchmarks/projector_shots.py --out docs/static/projector [--label after] [--all-edges]

`--all-edges` draws every edge the shown labels select (the Roadmap tab's *All edges*); run the same command
with PYTHONPATH on another checkout to take the "before" images of that code.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import viser
from playwright.sync_api import sync_playwright

from slrs import Solved
from slrs.spite.labels import Spite
from slrs.workspace import load_workspace

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from tests.app.browser import launch_browser, poll_until, wait_for_nodes, wait_stable  # noqa: E402

SIZES = ((1280, 720), (1440, 900))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("docs/static/projector"))
    ap.add_argument("--label", default="after")
    ap.add_argument("--all-edges", action="store_true")
    args = ap.parse_args(argv)
    from slrs_app.workbench import Workbench

    ws = load_workspace()
    args.out.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as pw:
        browser = launch_browser(pw)
        for w, h in SIZES:  # a fresh workbench per size: each page opens as `slrs app` would
            server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
            bench = Workbench(server, ws, Spite.build(ws))
            tab = getattr(bench.roadmap_tab, "all_edges", None)
            if tab is not None:
                tab.value = bool(args.all_edges)
                bench.roadmap_view.set_all_edges(bool(args.all_edges))
            url = f"http://127.0.0.1:{server.get_port()}"
            page = browser.new_page(viewport={"width": w, "height": h})
            page.set_default_timeout(180_000)
            page.goto(url)
            wait_for_nodes(page, ["/roadmap/edges", "/shelf/board"], 180.0)
            page.wait_for_timeout(3000)
            wait_stable(page, 20.0)
            page.screenshot(path=str(args.out / f"{args.label}_open_{w}x{h}.png"))
            bench.solver_tab.algorithm.value = "lrs"
            s = bench.session
            while not s.finished:
                s.step()
            assert isinstance(s.result, Solved)
            tl = s.timeline
            assert tl is not None
            k = next(i for i in range(len(tl) - 1, -1, -1) if str(tl.steps[i].kind) == "motion validated")
            j = max(0, k - 3)
            bench.show_step(j)
            page.get_by_role("tab", name="Solver").click()
            poll_until(lambda j=j, b=bench: b.shown_step == j, 30.0)
            page.wait_for_timeout(3000)
            wait_stable(page, 20.0)
            page.screenshot(path=str(args.out / f"{args.label}_step_{w}x{h}.png"))
            page.close()
            server.stop()
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
