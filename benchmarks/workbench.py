"""Workbench latency: drag update -> new edge colours sent, time to a ready page, frames per second.

    python benchmarks/workbench.py [--scene shelf_3x6] [--moves 60] [--pages 3] [--screenshot static/workbench.png]
    python benchmarks/workbench.py --dense [--moves 40] [--pages 2] [--fps-seconds 6]
    python benchmarks/workbench.py --projector [--moves 30] [--pages 1] [--fps-seconds 6]

--projector: the default scene and shelf_wide with 16 objects, each after a full solver run (sLRS, its budget
bounds it), with every edge drawn (the Roadmap tab's All edges: the view before the default changed) and with the
default view (only what the step is about), in the same run: segments and scene nodes drawn, page-ready time,
drag-to-colours latency and frames per second.

--dense: the wide shelf (38 placements) with a 17,000-sample PRM (about 100k edges, built and cached on the first
run, SPITE's volumes too) and 20 objects, measured with the edge level of detail on (at most
RoadmapView.max_drawn segments drawn) and off (every edge the shown labels select: the baseline), in the same run.

Frames per second: the camera orbits continuously for a few seconds in headless Chromium's software renderer
(SwiftShader) at 1280x720, one render per animation frame; frames counted by three.js's renderer.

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
import tomllib
from pathlib import Path

import numpy as np
import viser
from slrs_app.model.editor import Editor
from slrs_app.model.rules import footprints_overlap
from slrs_app.views.roadmap import LINE_COLORS
from slrs_app.workbench import Workbench

from slrs import random_problem
from slrs.model.scene import Scene, scene_from_dict, scene_path
from slrs.rearrange.events import Solved
from slrs.spite.labels import VALID, Spite
from slrs.workspace import load_workspace

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

DENSE_BASE = "shelf_wide"  # 38 placements: room for 20 objects
DENSE_SAMPLES = 17_000  # PRM samples for about 100k roadmap edges on it (15,000 gave 91,300)
DENSE_OBJECTS = 20
DRAG_TARGET_MS = 50.0
PAGE_TARGET_S = 5.0
FPS_TARGET = 20.0
READY_NODES = ("/shelf/board", "/robot", "/roadmap/edges", "/objects/red/body", "/goals/red", "/placements")


def dense_scene(base: str = DENSE_BASE, samples: int = DENSE_SAMPLES) -> Scene:
    """The bundled `base` scene with a PRM of `samples` samples instead of its own (about 100k edges for the wide
    shelf at 15,000): the roadmap, grasps and SPITE volumes are built once and cached by content like any scene's."""
    path = scene_path(base)
    data = tomllib.loads(path.read_text())
    data["name"] = f"{data['name']}_{samples}"
    data["description"] = f"{data.get('description', base)}, PRM of {samples} samples (workbench benchmark)"
    data["planner"]["samples"] = samples
    return scene_from_dict(data, path)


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


def page_ready_s(browser, url: str, nodes: tuple[str, ...] = READY_NODES, keep: bool = False):
    """Seconds from navigation until every scene node exists in three.js and a frame has been drawn (with `keep`:
    also the page, left open).

    Polls on a 100 ms timer: Playwright's default polls once per animation frame, and in software WebGL
    a frame of this scene can take long enough to inflate the number severalfold.
    """
    from tests.app.browser import open_viser_page

    t0 = time.perf_counter()
    page = open_viser_page(browser, url, timeout_s=120.0)
    page.wait_for_function("(ns) => ns.every(n => window.__viserMutable?.nodeRefFromName?.[n] != null)",
                           arg=list(nodes), polling=100, timeout=300_000)
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    dt = time.perf_counter() - t0
    if keep:
        return dt, page
    page.close()
    return dt


FPS_JS = """async (seconds) => {
  const m = window.__viserMutable, info = window.__viserTestpoints.rendererInfo, cc = m.cameraControl;
  const f0 = info.render.frame, t0 = performance.now();
  let ticks = 0;
  while (performance.now() - t0 < seconds * 1000) {
    cc.rotate(0.004, 0, false);  // orbit a little every frame, as a user dragging the view would
    m.requestRender();
    await new Promise(r => requestAnimationFrame(r));
    ticks += 1;
  }
  const s = (performance.now() - t0) / 1000;
  return [ticks / s, (info.render.frame - f0) / s];
}"""


def frames_per_second(page, seconds: float) -> float:
    """Frames per second while the camera orbits for `seconds` (the page's own renderer counts the frames)."""
    from tests.app.browser import hide_toasts

    hide_toasts(page)
    page.evaluate(FPS_JS, 1.0)  # warm-up: shaders compiled, buffers uploaded
    # Frames shown: animation frames that rendered (the renderer's count alone would also count any extra
    # render passes; animation frames alone would count ticks with nothing drawn).
    ticks, renders = page.evaluate(FPS_JS, seconds)
    return float(min(ticks, renders))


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
    from tests.app.browser import hide_toasts, open_viser_page, wait_for_node, wait_stable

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


def dense_workbench(args: argparse.Namespace, server: viser.ViserServer) -> Workbench:
    """The workbench on the dense scene, its problem replaced by a random one with `args.objects` objects (seed 0),
    the first object selected (its blocked edges and the edges near it come first in the level of detail)."""
    from slrs.core.progress import TqdmProgress

    t0 = time.perf_counter()
    ws = load_workspace(dense_scene(samples=args.samples), progress=TqdmProgress())
    spite = Spite.build(ws, progress=TqdmProgress())
    print(f"dense scene {ws.scene.name}: {len(ws.roadmap.nodes):,} roadmap nodes, {len(ws.roadmap.edges):,} edges"
          f" (loaded or built in {time.perf_counter() - t0:.0f} s)")
    t0 = time.perf_counter()
    bench = Workbench(server, ws, spite)
    prob = random_problem(ws, args.objects, 0)
    bench.editor.set_problem(prob.names, prob.start, prob.goal, prob.shapes)
    bench.editor.select(prob.names[0])
    rv = bench.roadmap_view
    print(f"  workbench up in {time.perf_counter() - t0:.1f} s: {args.objects} objects, {rv.segment_count:,}"
          f" gripper-path segments, at most {rv.max_drawn:,} drawn")
    return bench


NO_LIMIT = 10**9  # "no level of detail": a budget no roadmap reaches
# (label, every label shown (valid edges too) or the default view, segment budget, fast lights)
MODES = (("default view, LOD 40k, fast lights", False, 40_000, True),
         ("default view, env lighting", False, 40_000, False),
         ("all edges, LOD 40k, fast lights", True, 40_000, True),
         ("all edges, LOD 10k, fast lights", True, 10_000, True),
         ("all edges, no LOD, fast lights", True, NO_LIMIT, True))


def set_mode(bench: Workbench, every: bool, limit: int, fast: bool) -> None:
    """Through the panel, as a user would: valid edges shown or not, the segment budget, fast lights or not."""
    tab = bench.roadmap_tab
    assert tab.max_drawn is not None and bench.scene_tab.fast is not None
    tab.toggles[VALID].value = every
    tab.max_drawn.value = limit
    bench.scene_tab.fast.value = fast


def run_dense(args: argparse.Namespace) -> int:
    """Drag latency, page-ready time and frames per second on the dense scene in the default view and with every
    edge shown, level of detail and fast lights on and off; page modes interleaved over `args.rounds` rounds (the
    machine's load drifts) and the medians compared."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        bench = dense_workbench(args, server)
        rv, e = bench.roadmap_view, bench.editor
        name = e.selected
        assert name is not None
        poses = drag_path(e, name, args.moves)
        res: dict[str, dict[str, list[float]]] = {m[0]: {"drag": [], "ready": [], "fps": []} for m in MODES}
        print(f"drag update -> new edge colours sent (server side, {len(poses)} updates of {name}):")
        for label, every, limit, fast in MODES:
            if not fast:
                continue  # (the lights do not change the server's work)
            set_mode(bench, every, limit, fast)
            ms = time_drags(bench, poses, name)
            res[label]["drag"] = ms
            print(f"  {label:36s} {summary(ms)}; drawing {rv.lod_counts[0]:,} of {rv.lod_counts[1]:,} edges"
                  f" ({len(rv.edges.points):,} segments)")
        if args.pages:
            from playwright.sync_api import sync_playwright

            from tests.app.browser import launch_browser

            url = f"http://127.0.0.1:{server.get_port()}"
            nodes = ("/shelf/board", "/robot", "/roadmap/edges", f"/objects/{name}/body", "/placements")
            print(f"page ready and frames per second at 1280x720 (headless Chromium, software WebGL), modes"
                  f" interleaved, {args.pages} round(s), {args.fps_seconds:.0f} s of orbiting each:")
            with sync_playwright() as pw:
                browser = launch_browser(pw)
                for r in range(args.pages):
                    for label, every, limit, fast in MODES:
                        set_mode(bench, every, limit, fast)
                        dt, page = page_ready_s(browser, url, nodes, keep=True)
                        f = frames_per_second(page, args.fps_seconds)
                        page.close()
                        res[label]["ready"].append(dt)
                        res[label]["fps"].append(f)
                        print(f"  round {r + 1} {label:36s} ready {dt:6.2f} s, {f:6.2f} frames/s"
                              f" ({len(rv.edges.points):,} segments; load {os.getloadavg()[0]:.1f})", flush=True)
                browser.close()
        set_mode(bench, *MODES[0][1:])
        load = ', '.join(f'{x:.1f}' for x in os.getloadavg())
        print(f"load average while measuring: {load} on {os.cpu_count()} cores")
        ok = {True: "OK", False: "MISSED"}
        med = {k: {q: statistics.median(v) if v else float("nan") for q, v in d.items()} for k, d in res.items()}
        print("medians (same run):")
        for label, *_ in MODES:
            m = med[label]
            print(f"  {label:36s} drag {m['drag']:7.2f} ms  ready {m['ready']:6.2f} s  {m['fps']:6.2f} frames/s")
        a, b = med[MODES[0][0]], med[MODES[1][0]]
        c, d, x = med[MODES[2][0]], med[MODES[3][0]], med[MODES[4][0]]
        drag_ok = ok[a['drag'] <= DRAG_TARGET_MS]
        print(f"  default view: drag {a['drag']:.1f} ms (target {DRAG_TARGET_MS:.0f} -> {drag_ok});"
              f" ready {a['ready']:.2f} s (target {PAGE_TARGET_S:.0f} -> {ok[a['ready'] <= PAGE_TARGET_S]});"
              f" {a['fps']:.2f} frames/s (target {FPS_TARGET:.0f} -> {ok[a['fps'] >= FPS_TARGET]}),"
              f" fast lights {a['fps'] / b['fps']:.2f}x the environment lighting's")
        print(f"  all edges: LOD 40k {c['fps'] / x['fps']:.2f}x and LOD 10k {d['fps'] / x['fps']:.2f}x the frame rate"
              f" without LOD; page ready {x['ready'] / c['ready']:.2f}x / {x['ready'] / d['ready']:.2f}x faster;"
              f" drag {x['drag'] / c['drag']:.2f}x / {x['drag'] / d['drag']:.2f}x faster")
    finally:
        server.stop()
    return 0


PROJECTOR_SCENES = (("shelf_3x6", None), ("shelf_wide", 16))
SCENE_NODES_JS = "() => Object.keys(window.__viserMutable.nodeRefFromName).length"


def run_projector(args: argparse.Namespace) -> int:
    """All edges vs the step's subject on two scenes after a full run: the cost of drawing, measured in one run."""
    from playwright.sync_api import sync_playwright

    from tests.app.browser import launch_browser

    rows = []
    with sync_playwright() as pw:
        browser = launch_browser(pw)
        for scene, objects in PROJECTOR_SCENES:
            ws = load_workspace(scene)
            spite = Spite.build(ws)
            server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
            try:
                bench = Workbench(server, ws, spite)
                if objects is not None:
                    bench.editor.random_problem(0, objects)
                s = bench.session
                s.budget_s = args.budget
                t0 = time.perf_counter()
                s.run_in_background()
                s.wait(args.budget + 600.0)
                tl = s.timeline
                print(f"{scene}, {len(bench.editor.layout.names)} objects: sLRS {len(tl or ())} steps, "
                      f"{type(s.result).__name__} in {time.perf_counter() - t0:.0f} s", flush=True)
                bench.show_step(None)
                name = bench.editor.layout.names[0]
                bench.editor.select(name)  # its best path is part of what the view draws
                poses = drag_path(bench.editor, name, args.moves)
                url = f"http://127.0.0.1:{server.get_port()}"
                nodes = ("/shelf/board", "/robot", "/roadmap/edges", f"/objects/{name}/body", "/placements")
                for label, every in (("all edges (before)", True), ("step's subject (default)", False)):
                    tab = bench.roadmap_tab
                    assert tab.all_edges is not None
                    tab.all_edges.value = every
                    with bench.editor.lock:
                        bench.roadmap_view.set_all_edges(every)
                    rv = bench.roadmap_view
                    segs = len(rv.edges.points) if rv.edges.visible else 0
                    ready, fps, scene_nodes = [], [], []
                    for _ in range(max(args.pages, 1)):
                        dt, page = page_ready_s(browser, url, nodes, keep=True)
                        scene_nodes.append(int(page.evaluate(SCENE_NODES_JS)))
                        fps.append(frames_per_second(page, args.fps_seconds))
                        page.close()
                        ready.append(dt)
                    ms = time_drags(bench, poses, name)
                    rows.append((scene, label, segs, statistics.median(scene_nodes), statistics.median(ready),
                                 statistics.median(ms) if ms else float("nan"), statistics.median(fps)))
                    print(f"  {label:26s} {segs:7,} segments  {rows[-1][3]:5.0f} scene nodes  ready "
                          f"{rows[-1][4]:6.2f} s  drag {rows[-1][5]:7.2f} ms (n={len(ms)})  "
                          f"{rows[-1][6]:5.2f} frames/s", flush=True)
            finally:
                server.stop()
        browser.close()
    load = os.getloadavg() if hasattr(os, "getloadavg") else "?"
    print(f"load average while measuring: {load} on {os.cpu_count()} cores")
    for i in range(0, len(rows), 2):
        before, after = rows[i], rows[i + 1]
        ratio = before[2] / after[2] if after[2] else float("inf")
        print(f"{before[0]}: the default view draws {ratio:.1f}x fewer segments than all edges")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", default=None)
    ap.add_argument("--moves", type=int, default=60)
    ap.add_argument("--pages", type=int, default=5,
                    help="page loads to time per robot style (--dense: rounds of the page modes; 0: skip)")
    ap.add_argument("--screenshot", type=Path, default=None, help="also write the README screenshot here")
    ap.add_argument("--fps-seconds", type=float, default=6.0, help="seconds of orbiting per frame-rate measurement")
    ap.add_argument("--dense", action="store_true",
                    help=f"{DENSE_OBJECTS} objects on {DENSE_BASE} with a {DENSE_SAMPLES}-sample PRM (~100k edges), "
                         "level of detail on vs off")
    ap.add_argument("--samples", type=int, default=DENSE_SAMPLES, help="--dense: PRM samples")
    ap.add_argument("--objects", type=int, default=DENSE_OBJECTS, help="--dense: objects on the shelf")
    ap.add_argument("--projector", action="store_true",
                    help="all edges vs the default view (the step's subject) on shelf_3x6 and shelf_wide with 16 "
                         "objects after a full run")
    ap.add_argument("--budget", type=float, default=120.0, help="--projector: the solver's time budget (s)")
    args = ap.parse_args()
    if args.dense:
        return run_dense(args)
    if args.projector:
        return run_projector(args)

    ws = load_workspace(args.scene)
    spite = Spite.build(ws)
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        bench = Workbench(server, ws, spite)
        rv = bench.roadmap_view
        if args.pages or args.screenshot:
            from playwright.sync_api import sync_playwright

            from tests.app.browser import launch_browser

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
                    _, page = page_ready_s(browser, url, keep=True)
                    f = frames_per_second(page, args.fps_seconds)
                    page.close()
                    print(f"frames per second at 1280x720 while orbiting (software WebGL): {f:.1f}"
                          f" vs target {FPS_TARGET:.0f} -> {'OK' if f >= FPS_TARGET else 'MISSED'}")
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
