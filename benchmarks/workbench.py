"""Workbench latency on the default roadmap: drag update -> new edge colours sent, and time to a ready page.

    python benchmarks/workbench.py [--scene shelf_3x6] [--moves 60] [--pages 3] [--screenshot static/workbench.png]

Drag: the workbench's real pipeline (pose check, SPITE update, labels, colours
assigned to the line node, i.e. queued for the websocket), timed per update
with the worker idle in between, so each number is one update's latency.
Baselines measured in the same run: SPITE's update + labels alone (the floor),
and re-adding the whole edge drawing on every update (what a naive view does).

Page: a fresh headless Chromium page until every scene node exists in three.js
and a frame has rendered, with the default (collision-mesh) robot and with the
detailed visual meshes.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import viser
from slrs_app.model.editor import Editor
from slrs_app.model.rules import footprints_overlap
from slrs_app.views.roadmap import LINE_COLORS
from slrs_app.workbench import Workbench

from slrs.rearrange.events import Solved
from slrs.roadmap.workspace import load_workspace
from slrs.spite.labels import VALID, Spite

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

DRAG_TARGET_MS = 50.0
PAGE_TARGET_S = 5.0
READY_NODES = ("/shelf/board", "/robot", "/roadmap/edges", "/objects/red/body", "/goals/red", "/placements")


def drag_path(editor: Editor, name: str, n: int) -> list[np.ndarray]:
    """`n` poses sweeping `name` back and forth across the front row of the board (all possible poses)."""
    C = editor.ws.scene.object_centres()
    c = editor.layout.centres[name]
    row = C[np.abs(C[:, 0] - c[0]) < 1e-9]
    lo, hi = row[:, 1].min(), row[:, 1].max()
    ys = lo + (hi - lo) * (0.5 - 0.5 * np.cos(np.linspace(0, 4 * np.pi, n)))
    poses = np.array([[c[0], y, c[2]] for y in ys])
    sc, lay = editor.ws.scene, editor.layout
    hit = footprints_overlap([lay.placed(sc, name, c) for c in poses], lay.others_placed(sc, name)).any(axis=1)
    return list(poses[~hit])


def time_drags(bench: Workbench, poses: list[np.ndarray], name: str = "red") -> list[float]:
    """Per-update latency (ms): submit -> colours assigned to the line node."""
    rv, e = bench.roadmap_view, bench.editor
    out = []
    e.drag(name, e.layout.centres[name], "start")
    assert e.drag_worker.wait_idle(10.0)
    for p in poses:
        sends = rv.sends
        t0 = time.perf_counter()
        e.drag(name, p, "update")
        assert e.drag_worker.wait_idle(10.0)
        if rv.sends > sends:
            out.append((time.perf_counter() - t0) * 1e3)
    e.drag(name, e.layout.centres[name], "end")
    e.drag_worker.wait_idle(10.0)
    return out


def time_spite_only(spite: Spite, bench: Workbench, poses: list[np.ndarray], name: str = "red") -> list[float]:
    out = []
    for p in poses:
        t0 = time.perf_counter()
        spite.update(name, p)
        spite.edge_labels()
        out.append((time.perf_counter() - t0) * 1e3)
    spite.update(name, bench.editor.layout.centres[name])
    return out


def time_naive_readd(server: viser.ViserServer, bench: Workbench, spite: Spite, poses: list[np.ndarray],
                     name: str = "red") -> list[float]:
    """Baseline: on every update recompute labels and re-add one node with every edge, coloured."""
    rv = bench.roadmap_view
    palette = {k: np.array(v, np.uint8) for k, v in LINE_COLORS.items()}
    out = []
    for p in poses:
        t0 = time.perf_counter()
        spite.update(name, p)
        lab = spite.edge_labels()
        colors = np.zeros((len(rv.owner), 2, 3), np.uint8)
        for k, rgb in palette.items():
            colors[lab[rv.owner] == k] = rgb
        server.scene.add_line_segments("/bench/naive", rv.points, colors, thickness=1.0, thickness_units="screen")
        out.append((time.perf_counter() - t0) * 1e3)
    server.scene.remove_by_name("/bench/naive")
    spite.update(name, bench.editor.layout.centres[name])
    return out


def summary(ms: list[float]) -> str:
    return f"median {statistics.median(ms):7.2f} ms   p90 {np.percentile(ms, 90):7.2f} ms   (n={len(ms)})"


def page_ready_s(browser, url: str) -> float:
    """Seconds from navigation until every scene node exists in three.js and a frame has been drawn.

    Polls on a 100 ms timer: Playwright's default polls once per animation frame, and in software WebGL
    a frame of this scene can take long enough to inflate the number severalfold.
    """
    from tests.browser import open_viser_page

    t0 = time.perf_counter()
    page = open_viser_page(browser, url, timeout_s=120.0)
    page.wait_for_function("(ns) => ns.every(n => window.__viserMutable?.nodeRefFromName?.[n] != null)",
                           arg=list(READY_NODES), polling=100, timeout=120_000)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    dt = time.perf_counter() - t0
    page.close()
    return dt


def stage_mid_replay(bench: Workbench) -> int:
    """Solve the scene's problem with sLRS and scrub the replay to just after the first lift (arm carrying a
    cylinder, the other objects in clear view), with the carried object selected (its best transfer path
    highlighted); returns the frame shown."""
    c = bench.session
    c.run_in_background()
    c.wait(120.0)
    if not isinstance(c.result, Solved):
        raise SystemExit(f"screenshot: the scene's problem was not solved ({c.result})")
    tl = bench.replay.timeline
    held = np.flatnonzero(tl.held >= 0)
    breaks = np.flatnonzero(np.diff(held) > 1)
    first = held[: breaks[0] + 1] if len(breaks) else held
    k = int(first[int(0.12 * len(first))])
    bench.editor.select(tl.names[tl.held[k]])
    bench.replay_tab.scrub.value = k
    return k


def readme_screenshot(browser, url: str, bench: Workbench, out: Path) -> None:
    """The README picture: sLRS's run on the default problem, mid-replay (the arm carrying a cylinder), its tree
    beside the shelf, the unknown/invalid edges and the carried object's best path, the Solver tab's legend."""
    from tests.browser import hide_toasts, open_viser_page, wait_for_node, wait_stable

    k = stage_mid_replay(bench)
    page = open_viser_page(browser, url, timeout_s=120.0)
    for n in READY_NODES + ("/tree/nodes", "/roadmap/best"):
        wait_for_node(page, n, timeout_s=120.0)
    hide_toasts(page)
    page.get_by_role("tab", name="Solver").click()
    time.sleep(1.5)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(wait_stable(page, timeout_s=8.0))
    page.close()
    print(f"screenshot: {out} (replay frame {k} of {len(bench.replay.timeline)},"
          f" {len(bench.tree_view.nodes)} tree nodes)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default=None)
    ap.add_argument("--moves", type=int, default=60)
    ap.add_argument("--pages", type=int, default=5, help="page loads to time per robot style (0: skip)")
    ap.add_argument("--screenshot", type=Path, default=None, help="also write the README screenshot here")
    args = ap.parse_args()

    ws = load_workspace(args.scene)
    spite = Spite.build(ws)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        bench = Workbench(server, ws, spite)
        rv = bench.roadmap_view
        if args.pages or args.screenshot:
            from playwright.sync_api import sync_playwright

            from tests.browser import launch_browser

            url = f"http://127.0.0.1:{server.get_port()}"
            with sync_playwright() as pw:
                browser = launch_browser(pw)
                if args.screenshot:
                    readme_screenshot(browser, url, bench, args.screenshot)
                    bench.session.reset()
                if args.pages:
                    light = [page_ready_s(browser, url) for _ in range(args.pages)]
                    bench.scene_view.set_detailed_robot(True)
                    detailed = [page_ready_s(browser, url) for _ in range(args.pages)]
                    bench.scene_view.set_detailed_robot(False)
                    ml, md = statistics.median(light), statistics.median(detailed)
                    print("time to a ready page (headless Chromium, software WebGL)")
                    print(f"  default robot (collision meshes)  median {ml:5.2f} s"
                          f"  runs {[round(x, 2) for x in light]}")
                    print(f"  detailed robot (visual meshes)    median {md:5.2f} s"
                          f"  runs {[round(x, 2) for x in detailed]}")
                    verdict = 'OK' if ml <= PAGE_TARGET_S else 'MISSED'
                    print(f"  default: {ml:.2f} s vs target {PAGE_TARGET_S:.0f} s -> {verdict}"
                          f" ({md / ml:.2f}x faster than detailed)")
                browser.close()
        load = ', '.join(f'{x:.1f}' for x in os.getloadavg())
        print(f"load average while measuring: {load} on {os.cpu_count()} cores")
        poses = drag_path(bench.editor, "red", args.moves)
        print(f"scene {ws.scene.name}: {len(ws.roadmap.edges)} edges, {rv.segment_count} gripper-path segments")
        floor = time_spite_only(spite, bench, poses)
        shown = time_drags(bench, poses)
        kb = (np.asarray(rv.edges.points).nbytes + np.asarray(rv.edges.colors).nbytes) / 1e3
        print(f"  default view sends ~{len(rv.edges.points)} segments per update (points + colours, {kb:.0f} kB):"
              f" valid edges hidden")
        bench.roadmap_tab.toggles[VALID].value = True
        every = time_drags(bench, poses)
        print(f"  every edge drawn: colours of {rv.segment_count} segments per update"
              f" ({np.asarray(rv.edges.colors).nbytes / 1e3:.0f} kB)")
        bench.roadmap_tab.toggles[VALID].value = False
        naive = time_naive_readd(server, bench, spite, poses)
        m = statistics.median(shown)
        print("drag update -> new edge colours sent (server side)")
        print(f"  SPITE update + labels only (floor) {summary(floor)}")
        print(f"  workbench, default view            {summary(shown)}")
        print(f"  workbench, every edge drawn        {summary(every)}")
        print(f"  baseline: re-add all edges          {summary(naive)}")
        verdict = 'OK' if m <= DRAG_TARGET_MS else 'MISSED'
        print(f"  default view: {m:.1f} ms vs target {DRAG_TARGET_MS:.0f} ms -> {verdict}"
              f" ({DRAG_TARGET_MS / m:.1f}x headroom); every edge: {statistics.median(every):.1f} ms;"
              f" {statistics.median(naive) / m:.1f}x faster than re-adding")
    finally:
        server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
