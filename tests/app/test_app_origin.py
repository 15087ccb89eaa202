"""The workbench refuses websockets from other origins: a page served on another port, in real Chromium,
cannot connect, so it can neither read the GUI state nor send GUI messages (the only way to the disk).

The same hostile page against a plain viser 1.1.1 server connects and receives the GUI state: the test
can fail, and shows what the check prevents.
"""

from __future__ import annotations

import http.server
import threading
from collections.abc import Iterator

import pytest
import viser
from playwright.sync_api import Browser
from slrs_app.origin import allowed_request, origin_checked_server

from tests.app.browser import open_viser_page

SECRET = "workbench-state-7f3a"

ATTACK = """<!doctype html><html><body><script>
window.result = {opened: false, messages: 0, closed: false};
const ws = new WebSocket("ws://127.0.0.1:%d", ["viser-v%s"]);
ws.binaryType = "arraybuffer";
ws.onopen = () => { window.result.opened = true; };
ws.onmessage = (m) => { window.result.messages += 1; };
ws.onerror = () => { window.result.closed = true; };
ws.onclose = () => { window.result.closed = true; };
setTimeout(() => { window.result.done = true; }, 2500);
</script></body></html>"""


@pytest.fixture
def other_origin() -> Iterator[tuple[int, dict[str, bytes]]]:
    """An HTTP server on another port serving whatever page the test puts in the dict."""
    pages: dict[str, bytes] = {}

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            body = pages.get(self.path, b"")
            self.send_response(200 if body else 404)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        yield httpd.server_address[1], pages
    finally:
        httpd.shutdown()
        httpd.server_close()


def _attack(browser: Browser, attacker_port: int, pages: dict[str, bytes], target_port: int) -> dict:
    pages["/attack.html"] = (ATTACK % (target_port, viser.__version__)).encode()
    page = browser.new_page()
    try:
        page.goto(f"http://127.0.0.1:{attacker_port}/attack.html")
        page.wait_for_function("() => window.result && window.result.done", timeout=20_000)
        return page.evaluate("() => window.result")
    finally:
        page.close()


def _server_with_state(server: viser.ViserServer) -> viser.ViserServer:
    server.gui.add_text("Scene", SECRET)
    return server


@pytest.mark.browser
def test_page_from_another_origin_cannot_connect(browser: Browser, other_origin: tuple[int, dict[str, bytes]]) -> None:
    attacker_port, pages = other_origin
    plain = _server_with_state(viser.ViserServer(host="127.0.0.1", port=0, verbose=False))
    guarded = _server_with_state(origin_checked_server(host="127.0.0.1", port=0, verbose=False))
    try:
        # Control: unguarded viser lets the hostile page in and streams it the GUI state.
        exposed = _attack(browser, attacker_port, pages, plain.get_port())
        assert exposed["opened"] and exposed["messages"] > 0, exposed
        # The guarded server refuses the handshake: nothing is read, nothing can be sent.
        refused = _attack(browser, attacker_port, pages, guarded.get_port())
        assert refused == {"opened": False, "messages": 0, "closed": True, "done": True}, refused
        assert not guarded.get_clients()
        # The workbench's own page still connects and sees its state.
        own = open_viser_page(browser, f"http://127.0.0.1:{guarded.get_port()}")
        try:
            own.wait_for_function("(s) => document.body.innerHTML.includes(s)", arg=SECRET, timeout=20_000)
        finally:
            own.close()
    finally:
        plain.stop()
        guarded.stop()


@pytest.mark.parametrize(
    ("headers", "ok"),
    [
        ({"Host": "127.0.0.1:8080", "Upgrade": "websocket", "Origin": "http://127.0.0.1:8080"}, True),
        ({"Host": "localhost:8080", "Upgrade": "websocket", "Origin": "http://localhost:8080"}, True),
        ({"Host": "[::1]:8080", "Upgrade": "websocket", "Origin": "http://[::1]:8080"}, True),
        ({"Host": "127.0.0.1:8080"}, True),  # the page itself
        ({"Host": "127.0.0.1:8080", "Upgrade": "websocket", "Origin": "http://127.0.0.1:9999"}, False),
        ({"Host": "127.0.0.1:8080", "Upgrade": "websocket", "Origin": "https://evil.example"}, False),
        ({"Host": "127.0.0.1:8080", "Upgrade": "websocket", "Origin": "null"}, False),
        ({"Host": "127.0.0.1:8080", "Upgrade": "websocket"}, False),
        # DNS rebinding: origin and host agree, but the name is not this server's.
        ({"Host": "evil.example:8080", "Upgrade": "websocket", "Origin": "http://evil.example:8080"}, False),
        ({"Host": "evil.example:8080"}, False),
        ({}, False),
    ],
)
def test_allowed_request(headers: dict[str, str], ok: bool) -> None:
    class H(dict):
        def get(self, k: str, d: object = None) -> object:
            return next((v for kk, v in self.items() if kk.lower() == k.lower()), d)

    assert (allowed_request(H(headers), "127.0.0.1") is None) is ok
