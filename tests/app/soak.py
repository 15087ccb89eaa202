"""A workbench soak: several browser tabs drag objects at once while another tab steps, runs and resets the solver.

Shared by tests/app/test_app_soak.py (a short run) and benchmarks/soak.py (the full 5 tabs x 1,000 drags).

Drags are driven from each page's own JavaScript through viser's client (`__viserMutable.sendMessage`), with
the same messages and the same local pose bookkeeping as a mouse drag of a transform gizmo (drag start,
updates, drag end; the dragging tab moves its own copy of the object first, as PivotControls does): the
server cannot tell them from a user's, and hundreds fit in seconds where mouse moves in software WebGL take
one second each. Solver buttons are real clicks. At the end the server must have raised nothing, no two
objects may overlap or share a placement, and every tab (and a tab opened afterwards) must show each object
exactly where the server has it. A tab whose pose records are right but whose drawing lags gets its poses
marked for viser's frame loop once more (reported as `nudged`), and must then draw them.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any, TextIO

import numpy as np
from playwright.sync_api import Browser, Locator, Page
from playwright.sync_api import TimeoutError as PlaywrightTimeoutError
from slrs_app.model.rules import footprints_overlap
from slrs_app.workbench import Workbench

from tests.app.browser import CHROMIUM_ARGS, CHROMIUM_PATH, wait_for_nodes

SOAK_VIEWPORT = {"width": 480, "height": 360}  # small pages: five browser pages share two cores
CONTROL_VIEWPORT = {"width": 800, "height": 1000}
READY_NODES = ("/shelf/board", "/roadmap/edges", "/placements")

# Runs in a page: `n` drags of random objects, each a start, `updates` moves and an end, like a gizmo drag.
# Targets: a placement's centre with noise (most), far off the shelf (refused), onto another object (refused
# or snapped elsewhere). Resolves with the number of drags sent.
DRAG_JS = """
async ({names, targets, n, updates, seed, pause_ms}) => {
  const m = window.__viserMutable;
  let s = seed >>> 0;
  const rnd = () => { s = (s + 0x6D2B79F5) >>> 0; let t = s;
    t = Math.imul(t ^ (t >>> 15), t | 1); t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296; };
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
  const tree = window.__viserSceneTree;
  for (let i = 0; i < n; i++) {
    const name = "/objects/" + names[Math.floor(rnd() * names.length)];
    const node = tree.getState()[name];
    const pose = m.nodePoseData[name];
    if (node === undefined || pose === undefined) { await sleep(pause_ms); continue; }
    const owner = node.message.owner ?? "";
    m.sendMessage({type: "TransformControlsDragStartMessage", name, owner});
    const z = pose.position[2];
    for (let k = 0; k < updates; k++) {
      const r = rnd();
      let p;
      if (r < 0.1) p = [pose.position[0] + 2.0, pose.position[1], z];             // off the shelf
      else if (r < 0.2) {                                                           // onto another object
        const other = m.nodePoseData["/objects/" + names[Math.floor(rnd() * names.length)]];
        p = other ? [other.position[0] + 0.005, other.position[1], z] : [0, 0, z];
      } else {
        const t = targets[Math.floor(rnd() * targets.length)];
        p = [t[0] + (rnd() - 0.5) * 0.04, t[1] + (rnd() - 0.5) * 0.04, z];
      }
      // What PivotControls' onDrag does in the dragging tab: its own copy moves, then the update goes out.
      pose.position = p;
      const obj = m.nodeRefFromName[name];
      if (obj) obj.position.set(p[0], p[1], p[2]);
      m.sendMessage({type: "TransformControlsUpdateMessage", name, wxyz: pose.wxyz, position: p, owner});
      await sleep(pause_ms);
    }
    m.sendMessage({type: "TransformControlsDragEndMessage", name, owner});
    await sleep(pause_ms);
  }
  return n;
}
"""

# What a page shows of every object: its three.js position (drawn) and its pose record (applied on redraw).
SHOWN_JS = """(names) => {
  const m = window.__viserMutable, out = {};
  for (const n of names) {
    const o = m.nodeRefFromName["/objects/" + n], p = m.nodePoseData["/objects/" + n];
    out[n] = [o ? o.position.toArray() : null, p ? p.position : null];
  }
  return out;
}"""


# A page's frame count and WebGL context losses (counted by HIDE_JS), to tell a stalled page from a wrong state.
HEALTH_JS = """() => ({frames: window.__frames, contextLost: window.__contextLost,
  canvases: document.querySelectorAll("canvas").length, hidden: document.hidden})"""


# Marks the objects' poses for viser's frame loop to apply again (what viser itself does before a render capture,
# for a node whose pose update raced its remount): a tab whose pose records are right but whose three.js objects
# still stand elsewhere then shows whether only that flag was lost.
NUDGE_JS = """(names) => { const m = window.__viserMutable;
  for (const n of names) { const p = m.nodePoseData["/objects/" + n]; if (p) p.poseUpdateState = "needsUpdate"; } }"""


class ErrorTap:
    """Counts tracebacks written to stderr (viser's callback errors, the drag worker's) and uncaught thread
    exceptions while active; the text is passed through."""

    def __init__(self) -> None:
        self.tracebacks: list[str] = []
        self._old: TextIO | None = None
        self._old_hook: Any = None
        self._lock = threading.Lock()

    def write(self, text: str) -> int:
        if "Traceback" in text:
            with self._lock:
                self.tracebacks.append(text)
        assert self._old is not None
        return self._old.write(text)

    def flush(self) -> None:
        if self._old is not None:
            self._old.flush()

    def __enter__(self) -> ErrorTap:
        self._old, sys.stderr = sys.stderr, self  # type: ignore[assignment]
        self._old_hook = threading.excepthook

        def hook(args: threading.ExceptHookArgs) -> None:
            with self._lock:
                self.tracebacks.append(f"{args.thread}: {args.exc_type.__name__}: {args.exc_value}")
            self._old_hook(args)

        threading.excepthook = hook
        return self

    def __exit__(self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None) -> None:
        sys.stderr = self._old  # type: ignore[assignment]
        threading.excepthook = self._old_hook


@dataclass
class SoakResult:
    drags: int
    tabs: int
    solver_clicks: dict[str, int]
    seconds: float  # drags sent, start to the last drag's end
    converge_s: float  # from the server going quiet to every tab showing its state
    tracebacks: list[str]
    overlaps: list[tuple[str, str]]
    shared_placements: list[int]
    mismatches: list[str] = field(default_factory=list)
    off_grid: list[str] = field(default_factory=list)  # objects left between placements (a drop that never landed)
    drops_processed: int = 0
    clicks_while_dragging: int = 0  # solver clicks made while drags were still being sent or processed
    drain_s: float = 0.0  # from the last drag sent to the server quiet (its backlog of drops worked through)
    nudged: list[str] = field(default_factory=list)  # tabs whose pose records were right but not applied in time


# From the start, frames at ~10 a second, the canvas hidden and nothing rasterised: the checks read the page's
# scene state (three.js objects and pose records, which its frame loop still updates; viser handles messages once a
# frame), and WebGL here is software rendering: pages drawing 60 frames a second kept a new page from mounting for
# minutes on two busy cores, and at 10 frames the tall control page spent 60% of its time blocked in WebGL calls
# waiting for its GPU process to rasterise, so that its buttons could not be clicked for 90 s at a time.
FRAME_MS = 100
HIDE_JS = """{
  const raf = window.requestAnimationFrame.bind(window);
  window.__frames = 0; window.__contextLost = 0;
  window.requestAnimationFrame = (cb) => setTimeout(() => raf((t) => { window.__frames++; cb(t); }), FRAME_MS);
  document.addEventListener("webglcontextlost", () => { window.__contextLost++; }, true);
  const draws = ["clear", "drawArrays", "drawElements", "drawArraysInstanced", "drawElementsInstanced",
                 "drawRangeElements"];
  for (const C of [window.WebGLRenderingContext, window.WebGL2RenderingContext]) {
    if (!C) continue;
    for (const f of draws) if (C.prototype[f]) C.prototype[f] = function () {};
  }
}
document.addEventListener("DOMContentLoaded", () => {
  const s = document.createElement("style");
  s.textContent = "[class*='mantine-Notifications-root']{display:none!important} canvas{visibility:hidden!important}";
  document.head.appendChild(s);
});""".replace("FRAME_MS", str(FRAME_MS))


def open_tab(browser: Browser, url: str, viewport: dict[str, int] | None = None) -> Page:
    """A workbench page in a browser of its own, launched like `browser`: pages of one browser share one GPU
    process, and there a second page's WebGL scene took 30 s and more to mount on two busy cores (3 s alone)."""
    own = browser.browser_type.launch(executable_path=CHROMIUM_PATH, args=CHROMIUM_ARGS)
    page = own.new_page(viewport=viewport or SOAK_VIEWPORT)  # type: ignore[arg-type]
    page.add_init_script(HIDE_JS)
    page.goto(url, wait_until="domcontentloaded", timeout=60_000)
    wait_for_nodes(page, READY_NODES, 90.0)
    return page


def close_tab(page: Page) -> None:
    b = page.context.browser
    page.close()
    if b is not None:
        b.close()


def server_state(bench: Workbench) -> dict[str, np.ndarray]:
    """Where the server has each object: the layout, which must equal what its gizmo handle was last sent."""
    e = bench.editor
    with e.lock:
        return {n: e.layout.centres[n].copy() for n in e.layout.names}


def mismatches(bench: Workbench, pages: list[Page], tol: float = 1e-5) -> list[str]:
    """What differs between the server's layout, its gizmo handles and each page (empty when all agree)."""
    state = server_state(bench)
    out = []
    for n, c in state.items():
        h = bench.scene_view.controls.get(n)
        if h is None or not np.allclose(h.position, c, atol=tol):
            out.append(f"server handle {n}: {None if h is None else h.position} != layout {c}")
    for i, page in enumerate(pages):
        shown = page.evaluate(SHOWN_JS, list(state))
        before = len(out)
        for n, c in state.items():
            drawn, pose = shown[n]
            for what, v in (("drawn", drawn), ("pose", pose)):
                if v is None or not np.allclose(v, c, atol=tol):
                    out.append(f"tab {i} {what} {n}: {v} != server {c.tolist()}")
        if len(out) > before:
            out.append(f"tab {i} health: " + str(page.evaluate(HEALTH_JS)))
    return out


def overlaps(bench: Workbench) -> tuple[list[tuple[str, str]], list[int]]:
    """Pairs of objects that overlap, and placements that two objects stand on."""
    e = bench.editor
    with e.lock:
        sc, lay = e.ws.scene, e.layout
        names = list(lay.names)
        placed = [lay.placed(sc, n) for n in names]
        hit = footprints_overlap(placed, placed)
        pairs = [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names)) if hit[i, j]]
        on = [lay.placement_of[n] for n in names]
    shared = sorted({p for p in on if p is not None and on.count(p) > 1})
    return pairs, shared


def converge(bench: Workbench, pages: list[Page], names: list[str], timeout_s: float) -> tuple[list[str], list[str]]:
    """Waits up to `timeout_s` for every page to show the server's state; a page whose pose records are right but
    whose drawing lags gets its poses marked for viser's frame loop once more and as long again. Returns what
    still differs and the pages nudged."""
    deadline = time.monotonic() + timeout_s
    wrong = mismatches(bench, pages)
    while wrong and time.monotonic() < deadline:
        time.sleep(0.02)
        wrong = mismatches(bench, pages)
    nudged = []
    for i, page in enumerate(pages):
        if any(w.startswith(f"tab {i} drawn") for w in wrong) and not any(w.startswith(f"tab {i} pose")
                                                                         for w in wrong):
            nudged.append(f"tab {i}: {[w for w in wrong if w.startswith(f'tab {i} ')][-1]}")
            page.evaluate(NUDGE_JS, names)
    if nudged:
        deadline = time.monotonic() + timeout_s
        while wrong and time.monotonic() < deadline:
            time.sleep(0.02)
            wrong = mismatches(bench, pages)
    return wrong, nudged


MAX_ROUNDS_AFTER = 4  # rounds of the click cycle after the drags, at most, for every button to be clicked


def press(buttons: dict[str, Locator], name: str, tries: int = 9, timeout_ms: int = 10_000) -> str:
    """Click button `name`, or Reset when it is disabled, as a user would (a finished run cannot step or run:
    it ends at once when a drop leaves an object between placements); returns the button clicked. A button
    enabled when looked at can be disabled by the time the click lands (the page catches up with an earlier
    click), so each try is short and looks again; a page that lost its connection on a starved machine comes
    back on its first tab, so the Solver tab is opened again."""
    page = buttons[name].page
    for k in range(tries):
        try:
            if buttons[name].count() == 0:
                page.get_by_role("tab", name="Solver").click(timeout=timeout_ms)
            b = name if buttons[name].is_enabled(timeout=timeout_ms) else "Reset"
            buttons[b].click(timeout=timeout_ms)
            return b
        except PlaywrightTimeoutError:
            if k == tries - 1:
                raise
    raise AssertionError("unreachable")


def run_soak(bench: Workbench, browser: Browser, url: str, tabs: int = 5, drags: int = 1000, updates: int = 3,
             pause_ms: int = 4, seed: int = 0, converge_timeout_s: float = 30.0) -> SoakResult:
    """`tabs` - 1 tabs share `drags` drags; the last tab clicks Step, Run to end and Reset until they are done."""
    e = bench.editor
    names = list(e.layout.names)
    targets = e.ws.scene.object_centres()[:, :2].tolist()
    pages = [open_tab(browser, url) for _ in range(tabs - 1)]
    pages.append(open_tab(browser, url, CONTROL_VIEWPORT))  # tall enough to show the Solver tab's buttons
    draggers, control = pages[:-1], pages[-1]
    control.get_by_role("tab", name="Solver").click(timeout=90_000)
    buttons = {b: control.get_by_role("button", name=b, exact=True) for b in ("Step", "Run to end", "Reset")}
    clicks = dict.fromkeys(buttons, 0)
    per_tab = [drags // len(draggers) + (1 if i < drags % len(draggers) else 0) for i in range(len(draggers))]
    with ErrorTap() as tap:
        t0 = time.monotonic()
        for i, (page, n) in enumerate(zip(draggers, per_tab)):
            page.evaluate("(a) => { window.__soak = null; window.__soakRun = (" + DRAG_JS + ")(a)"
                          ".then((n) => { window.__soak = n; }, (err) => { window.__soak = String(err); }); }",
                          {"names": names, "targets": targets, "n": n, "updates": updates, "seed": seed + i,
                           "pause_ms": pause_ms})
        cycle = ("Step", "Step", "Run to end", "Step", "Reset")
        k = during = after = 0
        # Click until the drags are done and every button has been clicked: on a busy machine a click can take
        # seconds, and a count of clicks made while the drags ran would only measure the machine. A button
        # is disabled while a step is still running, and press() then clicks Reset instead, so one round of
        # the cycle may never run to the end; the rounds after the drags are bounded.
        while True:
            # In flight: a tab is still sending drags, or the server still has drops of them to process.
            dragging = e.drag_worker.pending() > 0 or not all(p.evaluate("() => window.__soak !== null")
                                                              for p in draggers)
            every = min(clicks.values()) >= 1
            if not dragging and k >= len(cycle) and (every or after >= MAX_ROUNDS_AFTER * len(cycle)):
                break
            after += not dragging
            b = press(buttons, cycle[k % len(cycle)])
            clicks[b] += 1
            during += dragging
            k += 1
            time.sleep(0.05)
        seconds = time.monotonic() - t0
        sent = [p.evaluate("() => window.__soak") for p in draggers]
        assert sent == per_tab, f"a tab's drag loop failed: {sent}"
        clicks[press(buttons, "Reset")] += 1
        # Quiet: the drops are processed and no solver runs (the Reset click reaches the server asynchronously).
        # Scripted drags arrive far faster than hands make them and every drag end is processed, so the server may
        # still work through a backlog: wait while it makes progress, fail once it stalls.
        done, stalled_since = e.drag_worker.processed, time.monotonic()
        while e.drag_worker.pending() or bench.session.running:
            if e.drag_worker.processed != done:
                done, stalled_since = e.drag_worker.processed, time.monotonic()
            assert time.monotonic() - stalled_since < converge_timeout_s, "the drag worker made no progress"
            time.sleep(0.02)
        assert e.drag_worker.wait_idle(converge_timeout_s)
        quiet = time.monotonic()
        drain = quiet - (t0 + seconds)
        wrong, nudged = converge(bench, pages, names, converge_timeout_s)
        converge_s = time.monotonic() - quiet
        # A tab opened now gets the state from viser's replay of the scene; its frame loop applies the poses
        # over its first frames, so it gets the same time to show them as the others.
        late = open_tab(browser, url)
        late_wrong, late_nudged = converge(bench, [late], names, converge_timeout_s)
        wrong += [w.replace("tab 0", "late tab", 1) for w in late_wrong]
        nudged += [w.replace("tab 0", "late tab", 1) for w in late_nudged]
        pairs, shared = overlaps(bench)
        off = [n for n, p in e.layout.placement_of.items() if p is None]
    for p in pages + [late]:
        close_tab(p)
    return SoakResult(sum(per_tab), tabs, clicks, seconds, converge_s, tap.tracebacks, pairs, shared, wrong, off,
                      e.drag_worker.processed, during, drain, nudged)
