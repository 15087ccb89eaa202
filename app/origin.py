"""Refuse websocket connections (and page requests) that do not come from the workbench's own page.

viser 1.1.1 does not check the `Origin` header, so any web page open in the user's browser could connect
to `ws://127.0.0.1:8080` and drive the GUI. Browsers always send `Origin` with a websocket handshake and
scripts cannot forge it, so the check is: the `Origin` must be the page the server itself serves, i.e.
`http(s)://` + the request's `Host`. That alone would let a DNS-rebinding page (evil.example resolving to
127.0.0.1) pass, so the `Host` must also be one the user could have typed for this server: an IP literal,
`localhost`, or the host name the server was started with.

viser builds its `websockets.asyncio.server.serve(..., process_request=...)` call inside a closure and
offers no hook, so `origin_checked_server` wraps that one call while the server starts (under a lock; the
server is up when `ViserServer(...)` returns) and puts the check in front of viser's own process_request.
Pinned to viser 1.1.1 (pyproject); any other version is refused rather than silently left unchecked.

With an `Access` (slrs_app.model.access), every request must also carry a valid token in its path: without one
it gets 403 and never the page or the scene. Each websocket is tagged with its token's role, and every message a
viewer's page sends passes `Access.viewer_may_send` before viser sees it: the check sits in viser's per-connection
receive loop (`viser.infra._infra._message_consumer`, wrapped once per process; connections not tagged as
viewers pass untouched), so no handler, present or added later, ever runs for a refused message.
"""

from __future__ import annotations

import dataclasses
import http
import ipaddress
import threading
import weakref
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any
from urllib.parse import urlsplit

from slrs_app.model.access import Access, Role, strip_token

from slrs import SlrsError

if TYPE_CHECKING:
    import viser

VISER_VERSION = "1.1.1"
_PATCH_LOCK = threading.Lock()
NO_TOKEN = "this workbench needs a token: open the URL `slrs app` printed"
# The role each accepted websocket connection was granted, and its server's Access (weak: a closed connection
# drops out).
_ROLES: weakref.WeakKeyDictionary[Any, tuple[Role, Access]] = weakref.WeakKeyDictionary()


def _host_name(netloc: str) -> str:
    """The host part of a `host[:port]` (IPv6 in brackets), lower-cased."""
    return (urlsplit("//" + netloc).hostname or "").lower()


def _is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def allowed_request(headers: Any, bound_host: str) -> str | None:
    """None if a request with these headers may be served, else why not (one line).

    `headers` maps header names to values (case-insensitive get, as websockets' Headers).
    """
    host = headers.get("Host")
    if not host:
        return "no Host header"
    name = _host_name(host)
    trusted = {"localhost", bound_host.lower()} - {"", "0.0.0.0", "::"}
    if not (_is_ip(name) or name in trusted or name.endswith(".localhost")):
        return f"Host {host!r} is not this workbench's address"
    if headers.get("Upgrade", "").lower() != "websocket":
        return None
    origin = headers.get("Origin")
    if origin is None:
        return "websocket without an Origin header"
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or parts.netloc.lower() != host.lower():
        return f"Origin {origin!r} is not this workbench's page ({host})"
    return None


def _checked(process_request: Callable | None, bound_host: str, access: Access | None = None) -> Callable:
    """viser's process_request with the Origin/Host check (and, with `access`, the token check) in front of it."""

    def process(connection: Any, request: Any) -> Any:
        reason = allowed_request(request.headers, bound_host)
        if reason is None and access is not None:
            role = access.role_of(request.path)
            if role is None:
                reason = NO_TOKEN
            else:
                _ROLES[connection] = (role, access)
                request = dataclasses.replace(request, path=strip_token(request.path))
        if reason is not None:
            return connection.respond(http.HTTPStatus.FORBIDDEN, f"refused: {reason}\n")
        return None if process_request is None else process_request(connection, request)

    return process


def role_of_connection(connection: Any) -> Role:
    """The role of an accepted websocket connection (the presenter's on a server without tokens)."""
    return _ROLES.get(connection, (Role.PRESENTER, None))[0]


def role_of_client(server: viser.ViserServer, client_id: int) -> Role:
    """The role of a connected page of `server` (viser 1.1.1 keeps each client's connection in its websocket
    server's `_live_connections`)."""
    connection = server._websock_server._live_connections.get(client_id)
    return Role.VIEWER if connection is None else role_of_connection(connection)


def _viewer_filter(connection: Any, handle: Callable[[Any], None]) -> Callable[[Any], None]:
    """`handle` (viser's dispatch of one received message) for a viewer's connection: refused messages are
    dropped and counted."""

    def filtered(message: Any) -> None:
        tagged = _ROLES.get(connection)
        if tagged is not None and tagged[0] is Role.VIEWER:
            access = tagged[1]
            if not access.viewer_may_send(type(message).__name__, getattr(message, "uuid", None)):
                access.refused += 1
                return
        handle(message)

    return filtered


def _install_message_filter() -> None:
    """Wrap viser's per-connection receive loop once, so every message from a viewer passes the filter."""
    import viser.infra._infra as infra

    original = infra._message_consumer
    if getattr(original, "_slrs_filtered", False):
        return

    async def consumer(websocket: Any, handle_message: Callable[[Any], None], message_class: type) -> None:
        await original(websocket, _viewer_filter(websocket, handle_message), message_class)

    consumer._slrs_filtered = True  # type: ignore[attr-defined]
    infra._message_consumer = consumer


@contextmanager
def _guarded_serve(bound_host: str, access: Access | None = None) -> Iterator[None]:
    """While active, `websockets.asyncio.server.serve` gets the Origin (and token) check in its process_request."""
    import websockets.asyncio.server as ws_server

    original = ws_server.serve

    def serve(*args: Any, **kwargs: Any) -> Any:
        kwargs["process_request"] = _checked(kwargs.get("process_request"), bound_host, access)
        return original(*args, **kwargs)

    with _PATCH_LOCK:
        ws_server.serve = serve  # type: ignore[assignment,misc]
        try:
            yield
        finally:
            ws_server.serve = original  # type: ignore[misc]


def origin_checked_server(host: str = "127.0.0.1", port: int = 8080, access: Access | None = None,
                          **kwargs: Any) -> viser.ViserServer:
    """A started `viser.ViserServer` that refuses websocket connections from any page but its own and, with
    `access`, every request without a valid token and every editing message from a viewer."""
    import viser

    if viser.__version__ != VISER_VERSION:
        raise SlrsError(f"viser {viser.__version__} is installed; the workbench's Origin check is written "
                        f"for viser {VISER_VERSION} (pip install viser=={VISER_VERSION})")
    if access is not None:
        _install_message_filter()
    with _guarded_serve(host, access):
        return viser.ViserServer(host=host, port=port, **kwargs)
