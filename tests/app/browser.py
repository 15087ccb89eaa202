"""Helpers for driving a viser page in headless Chromium via Playwright (sync API).

Typical use (the fixtures in ``tests/app/conftest.py`` wrap the first two steps)::

    browser = launch_browser(playwright)
    page = open_viser_page(browser, f"http://127.0.0.1:{server.get_port()}")
    wait_for_node(page, "/my_box")
    hide_toasts(page)
    screenshot(page, "my_box")
    x, y = project_to_screen(page, (0.0, 0.0, 0.5))
    page.mouse.move(x, y)

Coordinates passed to :func:`project_to_screen` are *viser world* coordinates
(what Python sees, +Z up by default).  viser's three.js scene is +Y up; the
conversion is the world matrix of the root scene node (``nodeRefFromName[""]``),
which the helper applies before ``Vector3.project(camera)``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import viser
from playwright.sync_api import Browser, Page, Playwright

REPO_ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS_DIR = Path(os.environ.get("SLRS_TEST_ARTIFACTS", REPO_ROOT / "test-artifacts"))
CHROMIUM_PATH = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
VIEWPORT = {"width": 1280, "height": 720}


def launch_browser(playwright: Playwright, headless: bool = True) -> Browser:
    """Launch the system Chromium (never a Playwright-downloaded one)."""
    return playwright.chromium.launch(
        executable_path=CHROMIUM_PATH, args=CHROMIUM_ARGS, headless=headless
    )


def server_url(server: viser.ViserServer) -> str:
    """URL of a running viser server (tests bind it to 127.0.0.1)."""
    return f"http://127.0.0.1:{server.get_port()}"


def open_viser_page(browser: Browser, url: str, timeout_s: float = 30.0) -> Page:
    """Open ``url`` in a fresh 1280x720 page and wait for the viser client to mount."""
    page = browser.new_page(viewport=VIEWPORT)
    # Software WebGL on a loaded 2-core machine can take a minute to act on one click (measured: 50 s for a
    # tab click on main at load 10); Playwright's 30 s default then fails tests that are only slow.
    page.set_default_timeout(120_000)
    page.goto(url, wait_until="domcontentloaded", timeout=timeout_s * 1000)
    page.wait_for_function(
        "() => window.__viserMutable != null && window.__viserMutable.camera != null",
        timeout=timeout_s * 1000,
    )
    return page


def poll_until(cond: Callable[[], bool], timeout_s: float = 15.0, interval_s: float = 0.1) -> bool:
    """Poll `cond` until it holds or `timeout_s` passes; its last answer."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(interval_s)
    return cond()


def wait_for_node(page: Page, name: str, timeout_s: float = 15.0) -> None:
    """Wait until the scene node ``name`` (e.g. ``"/probe_box"``) exists in three.js."""
    page.wait_for_function(
        "(name) => window.__viserMutable?.nodeRefFromName?.[name] != null",
        arg=name,
        timeout=timeout_s * 1000,
    )


def wait_for_nodes(page: Page, names: Sequence[str], timeout_s: float = 60.0) -> None:
    """Wait until every scene node in ``names`` exists in three.js, polling on a timer (Playwright's default
    polls every animation frame, and software-WebGL frames of the workbench's scene are slow)."""
    page.wait_for_function("(ns) => ns.every(n => window.__viserMutable?.nodeRefFromName?.[n] != null)",
                           arg=list(names), polling=100, timeout=timeout_s * 1000)


def wait_for_text(page: Page, text: str, timeout_s: float = 60.0) -> None:
    """Wait until the page's visible text contains ``text`` (a panel's sentence, a step counter)."""
    page.wait_for_function("(t) => document.body.innerText.includes(t)", arg=text, polling=100,
                           timeout=timeout_s * 1000)


# The search-tree views draw one batched mesh per node status shape under PREFIX/nodes/.
_TREE_NODES_JS = """(prefix) => { const st = window.__viserSceneTree.getState(); let n = 0;
  for (const k of ['sphere', 'cube', 'diamond', 'cross', 'cone']) { const s = st[prefix + '/nodes/' + k];
    if (s) n += s.message.props.batched_positions.length / 3; } return n; }"""

_WORLD_JS = """(name) => { const m = window.__viserMutable; const o = m.nodeRefFromName[name]; if (!o) return null;
  o.updateWorldMatrix(true, false); const v = m.camera.position.clone().setFromMatrixPosition(o.matrixWorld);
  const root = m.nodeRefFromName['']; root.updateWorldMatrix(true, false);
  v.applyMatrix4(root.matrixWorld.clone().invert()); return v.toArray(); }"""


def tree_nodes_drawn(page: Page, prefix: str = "/tree") -> int:
    """How many search-tree nodes the page draws under ``prefix`` (the solver's tree, or a compared one)."""
    return int(page.evaluate(_TREE_NODES_JS, prefix))


def node_world(page: Page, name: str) -> list[float] | None:
    """Where the page has scene node ``name``'s origin, in viser world coordinates; None if it has no such node."""
    return page.evaluate(_WORLD_JS, name)


def hide_toasts(page: Page) -> None:
    """Hide Mantine notification toasts so they don't cover the canvas or screenshots."""
    page.add_style_tag(
        content="[class*='mantine-Notifications-root']{display:none!important}"
    )


def wait_stable(page: Page, timeout_s: float = 5.0, interval_s: float = 0.2) -> bytes:
    """Return a screenshot once two consecutive captures are byte-identical.

    Gives up after ``timeout_s`` and returns the latest capture.
    """
    deadline = time.monotonic() + timeout_s
    prev = page.screenshot()
    while time.monotonic() < deadline:
        time.sleep(interval_s)
        cur = page.screenshot()
        if cur == prev:
            return cur
        prev = cur
    return prev


def screenshot(page: Page, name: str, timeout_s: float = 5.0) -> Path:
    """Save a settled screenshot to ``test-artifacts/NAME.png`` and return its path."""
    ARTIFACTS_DIR.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS_DIR / f"{name}.png"
    path.write_bytes(wait_stable(page, timeout_s=timeout_s))
    return path


# Shared JS: three.js-world Vector3 -> [page x, page y, ndc z].
_TO_PIXELS_JS = """
  const cam = m.camera;
  cam.updateMatrixWorld();  // also refreshes matrixWorldInverse, used by project()
  v.project(cam);  // -> NDC in [-1, 1], +y up
  const r = m.canvas.getBoundingClientRect();
  return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height, v.z];
"""

_PROJECT_JS = (
    """
([x, y, z]) => {
  const m = window.__viserMutable;
  // camera.position.clone() is a THREE.Vector3 (THREE is not a page global).
  const v = m.camera.position.clone().set(x, y, z);
  // viser world -> three.js world: the root node "" carries the up-direction
  // rotation (+Z up by default => root quaternion xyzw [-0.5, 0.5, 0.5, 0.5]).
  const root = m.nodeRefFromName[""];
  if (root) { root.updateWorldMatrix(true, false); v.applyMatrix4(root.matrixWorld); }
"""
    + _TO_PIXELS_JS
    + "}"
)

_NODE_JS = (
    """
(name) => {
  const m = window.__viserMutable;
  const obj = m.nodeRefFromName[name];
  obj.updateWorldMatrix(true, false);
  const v = m.camera.position.clone().setFromMatrixPosition(obj.matrixWorld);
"""
    + _TO_PIXELS_JS
    + "}"
)


def _check_depth(what: object, ndc_z: float) -> None:
    if not -1.0 <= ndc_z <= 1.0:
        raise ValueError(f"{what} is outside the view frustum (ndc z={ndc_z})")


def project_to_screen(page: Page, xyz: Sequence[float]) -> tuple[float, float]:
    """Project a viser-world point to page pixel coordinates (for ``page.mouse``).

    Raises ``ValueError`` if the point is behind the camera / outside the depth range.
    """
    px, py, ndc_z = page.evaluate(_PROJECT_JS, [float(c) for c in xyz])
    _check_depth(f"point {tuple(xyz)}", ndc_z)
    return float(px), float(py)


_PROJECT_MANY_JS = """(pts) => { const m = window.__viserMutable; const cam = m.camera; cam.updateMatrixWorld();
  const root = m.nodeRefFromName['']; root.updateWorldMatrix(true, false);
  const r = m.canvas.getBoundingClientRect();
  return pts.map(([x, y, z]) => { const v = cam.position.clone().set(x, y, z).applyMatrix4(root.matrixWorld);
    v.project(cam); return [r.left + (v.x + 1) / 2 * r.width, r.top + (1 - v.y) / 2 * r.height, v.z]; }); }"""


def project_many(page: Page, points: np.ndarray) -> np.ndarray:
    """Project viser-world points (n, 3) to page pixels in one round trip (one per point waits for the page's
    main thread each time, which software WebGL keeps busy): rows (x, y, ndc z); a row whose ndc z is outside
    [-1, 1] lies outside the view's depth range."""
    pts = np.asarray(points, float).reshape(-1, 3).tolist()
    return np.asarray(page.evaluate(_PROJECT_MANY_JS, pts), float).reshape(-1, 3)


def node_to_screen(page: Page, name: str) -> tuple[float, float]:
    """Page pixel coordinates of scene node ``name``'s origin (as currently rendered)."""
    px, py, ndc_z = page.evaluate(_NODE_JS, name)
    _check_depth(f"node {name!r}", ndc_z)
    return float(px), float(py)


def drag(
    page: Page,
    start: tuple[float, float],
    end: tuple[float, float],
    steps: int = 20,
    hold_s: float = 0.1,
) -> None:
    """Press at ``start``, move to ``end`` in ``steps`` increments, release."""
    page.mouse.move(*start)
    time.sleep(hold_s)
    page.mouse.down()
    time.sleep(hold_s)
    page.mouse.move(*end, steps=steps)
    time.sleep(hold_s)
    page.mouse.up()
