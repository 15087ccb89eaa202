"""Presenter and followers in a real headless Chromium: a page without a valid token is refused and never gets the
scene; a viewer's page that sends editing messages itself (by script, on a websocket of its own) changes nothing
on the server, while the same messages with the presenter's token do; a viewer follows the presenter's step and
camera, and stops following the camera when it detaches."""

from __future__ import annotations

import threading
import urllib.error
import urllib.request
from collections.abc import Iterator
from typing import Any

import msgspec
import numpy as np
import pytest
import viser
from playwright.sync_api import Browser, Page
from slrs_app.model.access import Access, Role
from slrs_app.origin import origin_checked_server
from slrs_app.workbench import Workbench
from viser import _messages as vm

from slrs.spite.labels import Spite
from slrs.workspace import Workspace
from tests.app.browser import hide_toasts, open_viser_page, poll_until, wait_for_nodes, wait_for_text

pytestmark = pytest.mark.browser

SECRET = "workbench-state-5c1d"
ACCESS_TOKENS = ("presenter-tok-3b9e", "viewer-tok-77aa")

OPEN = """async ([url, first]) => {
  const ws = new WebSocket(url, ["viser-vVERSION"]); ws.binaryType = "arraybuffer";
  const opened = await new Promise((ok) => { ws.onopen = () => ok(true); ws.onerror = () => ok(false);
                                             ws.onclose = () => ok(false); });
  if (!opened) return false;
  window.__ws = ws; ws.send(new Uint8Array(first)); return true; }""".replace("VERSION", viser.__version__)
SEND = """(messages) => { for (const m of messages) window.__ws.send(new Uint8Array(m)); return true; }"""


def _send_by_script(page: Page, server: viser.ViserServer, url: str, wire: list[list[int]]) -> None:
    """From `page`, on a websocket of its own to `url`: the first message (a camera: viser knows a page from its
    first camera), and once the server knows the page, the rest."""
    known = set(server.get_clients())
    assert page.evaluate(OPEN, [url, wire[0]]) is True
    assert poll_until(lambda: bool(set(server.get_clients()) - known), 60.0)
    page.evaluate(SEND, wire[1:])


def _send_from_python(server: viser.ViserServer, url: str, wire: list[list[int]]) -> Any:
    """The same as _send_by_script from a websocket client in the test, reading what the server sends."""
    from websockets.sync.client import connect

    known = set(server.get_clients())
    origin = url.replace("ws://", "http://").split("/t/")[0]
    conn = connect(url, subprotocols=[f"viser-v{viser.__version__}"], origin=origin, max_size=None)  # type: ignore[list-item,arg-type]

    def drain() -> None:
        try:
            while True:
                conn.recv()
        except Exception:  # closed at the end of the test
            return

    threading.Thread(target=drain, daemon=True).start()
    conn.send(bytes(wire[0]))
    assert poll_until(lambda: bool(set(server.get_clients()) - known), 60.0)
    for m in wire[1:]:
        conn.send(bytes(m))
    return conn


def _wire(message: vm.Message) -> list[int]:
    return list(msgspec.msgpack.encode(message.as_serializable_dict()))


def _get(url: str) -> tuple[int, str]:
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            return r.status, r.read(200).decode(errors="replace")
    except urllib.error.HTTPError as e:
        return e.code, e.read().decode(errors="replace")


@pytest.fixture
def tokened_bench(ws: Workspace, spite: Spite) -> Iterator[tuple[Workbench, Access, str]]:
    access = Access(*ACCESS_TOKENS)
    server = origin_checked_server(host="127.0.0.1", port=0, access=access, verbose=False)
    try:
        yield Workbench(server, ws, spite, access=access), access, f"http://127.0.0.1:{server.get_port()}"
    finally:
        server.stop()


def test_a_page_without_a_valid_token_is_refused(browser: Browser) -> None:
    access = Access(*ACCESS_TOKENS)
    server = origin_checked_server(host="127.0.0.1", port=0, access=access, verbose=False)
    server.gui.add_text("Scene", SECRET)
    base = f"http://127.0.0.1:{server.get_port()}"
    try:
        for path in ("/", "/t/wrong-token-123/", "/?token=" + access.presenter):
            status, body = _get(base + path)
            assert status == 403 and body.startswith("refused: this workbench needs a token"), (path, status, body)
            page = browser.new_page()
            try:
                page.goto(base + path)
                text = page.evaluate("() => document.body.innerText")
                assert "refused" in text and SECRET not in text
                assert page.evaluate("() => window.__viserMutable === undefined")
            finally:
                page.close()
        assert _get(base + access.url_path(Role.PRESENTER))[0] == 200
        own = open_viser_page(browser, base + access.url_path(Role.VIEWER))
        try:
            own.wait_for_function("(s) => document.body.innerHTML.includes(s)", arg=SECRET, timeout=60_000)
            # From the right page, a websocket without the token (or with a wrong one) is still refused.
            for ws_path in ("", "/t/wrong-token-123"):
                assert own.evaluate(OPEN, [f"ws://127.0.0.1:{server.get_port()}{ws_path}", []]) is False
        finally:
            own.close()
    finally:
        server.stop()


def _edits(bench: Workbench) -> tuple[list[list[int]], str, np.ndarray]:
    """Messages a page could send to step the solver, tick a box and drag an object to a free placement (after
    its camera, which a viewer may send)."""
    name = bench.editor.layout.names[0]
    centres = bench.editor.ws.scene.object_centres()
    taken = np.array(list(bench.editor.layout.centres.values()))
    free = next(c for c in centres if np.min(np.linalg.norm(taken[:, :2] - c[:2], axis=1)) > 1e-6)
    control = bench.scene_view.controls[name]
    tl = bench.solver_tab.timeline
    assert tl is not None
    camera = vm.ViewerCameraMessage((1.0, 0.0, 0.0, 0.0), (1.0, 1.0, 1.0), 1.0, 0.01, 100.0, 720, 1280,
                                    (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    msgs = [camera, vm.GuiUpdateMessage(bench.solver_tab.step_btn._impl.uuid, {"value": True}),
            vm.GuiUpdateMessage(tl.collapse._impl.uuid, {"value": True}),
            vm.TransformControlsDragStartMessage(control.name),
            vm.TransformControlsUpdateMessage(control.name, (1.0, 0.0, 0.0, 0.0), tuple(float(x) for x in free)),
            vm.TransformControlsDragEndMessage(control.name),
            vm.ScenePointerMessage("click", (0.0, 0.0, 2.0), (0.0, 0.0, -1.0), ((0.5, 0.5),), None)]
    return [_wire(m) for m in msgs], name, free


def test_a_viewer_that_sends_edits_by_script_changes_nothing(browser: Browser, tokened_bench) -> None:
    bench, access, base = tokened_bench
    port = base.rsplit(":", 1)[1]
    viewer = open_viser_page(browser, base + access.url_path(Role.VIEWER))
    try:
        wait_for_text(viewer, "cannot change the scene or run the solver", 120.0)
        wire, name, free = _edits(bench)
        before = bench.editor.layout.centres[name].copy()
        tl = bench.solver_tab.timeline
        assert tl is not None and bench.session.timeline is None and not tl.collapse.value
        _send_by_script(viewer, bench.server, f"ws://127.0.0.1:{port}{access.url_path(Role.VIEWER)[:-1]}", wire)
        assert poll_until(lambda: access.refused >= len(wire) - 1, 60.0), access.refused
        bench.editor.drag_worker.wait_idle()
        assert bench.session.timeline is None and not tl.collapse.value
        assert np.allclose(bench.editor.layout.centres[name], before)
        # Control: the same messages with the presenter's token do change the server.
        conn = _send_from_python(bench.server, f"ws://127.0.0.1:{port}{access.url_path(Role.PRESENTER)[:-1]}",
                                 wire)
        assert poll_until(lambda: bool(tl.collapse.value), 60.0)
        assert poll_until(lambda: np.allclose(bench.editor.layout.centres[name][:2], free[:2]), 60.0), \
            (bench.editor.layout.centres[name], free)
        # The drop is an edit, which resets the search (a step taken before it is gone): step once more after it.
        bench.editor.drag_worker.wait_idle()
        assert poll_until(lambda: not bench.editor.dragging(), 60.0)
        conn.send(bytes(wire[1]))
        assert poll_until(lambda: bench.session.timeline is not None, 60.0)
    finally:
        viewer.close()


def _camera(page: Page) -> list[float]:
    return page.evaluate("() => window.__viserMutable.camera.position.toArray()")


def test_a_viewer_follows_the_presenters_step_and_camera_until_it_detaches(browser: Browser, tokened_bench) -> None:
    bench, access, base = tokened_bench
    presenter = open_viser_page(browser, base + access.url_path(Role.PRESENTER))
    viewer = open_viser_page(browser, base + access.url_path(Role.VIEWER))
    try:
        for p in (presenter, viewer):
            wait_for_nodes(p, ["/roadmap/edges"], 120.0)
            hide_toasts(p)
            p.get_by_role("tab", name="Solver").click()
        wait_for_text(viewer, "Follow the presenter", 60.0)
        for k in (1, 2, 3):  # the presenter steps by hand; the viewer's panel shows each step
            presenter.get_by_role("button", name="Step", exact=True).click()
            wait_for_text(viewer, f"step {k} of {k}", 60.0)
        assert bench.followers.shared["step"] == 2
        # The presenter's camera, moved: the viewer's camera follows.
        clients = bench.server.get_clients()
        roles = {c.client_id: bench.followers.role(c) for c in clients.values()}
        assert sorted(roles.values()) == [Role.PRESENTER, Role.VIEWER]
        me = next(c for c in clients.values() if roles[c.client_id] is Role.PRESENTER)

        def same(p: Page, q: Page) -> bool:  # the two pages' three.js cameras
            return bool(np.allclose(_camera(p), _camera(q), atol=1e-3))

        start = _camera(presenter)
        me.camera.position = np.array([2.2, -1.7, 1.9])
        assert poll_until(lambda: not np.allclose(_camera(presenter), start, atol=1e-3), 60.0)
        assert poll_until(lambda: same(viewer, presenter), 60.0), (_camera(viewer), _camera(presenter))
        followed = _camera(viewer)
        # Detached (its own, allowed control), the viewer keeps its camera when the presenter moves.
        viewer.get_by_role("checkbox", name="Follow the presenter").click()
        assert poll_until(lambda: not any(bench.followers.following.values()), 60.0)
        me.camera.position = np.array([-1.5, 2.5, 2.0])
        assert poll_until(lambda: not np.allclose(_camera(presenter), followed, atol=1e-3), 60.0)
        assert np.allclose(_camera(viewer), followed, atol=1e-3)
        # Attached again: it catches up with the presenter's camera.
        viewer.get_by_role("checkbox", name="Follow the presenter").click()
        assert poll_until(lambda: same(viewer, presenter), 60.0), (_camera(viewer), _camera(presenter))
    finally:
        presenter.close()
        viewer.close()
