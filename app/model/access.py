"""Who may open the workbench and what they may do: the presenter's and the viewers' tokens, and which messages a
viewer's page may send.

A workbench reachable beyond this machine (any `--host` but a loopback address) needs a token in every page's
URL, `http://HOST:PORT/t/TOKEN/`: the path, not a query, because viser's page opens its websocket at the page's
path without the query, so the same token reaches the server with the page request and with the websocket
handshake. The presenter's token may edit and run everything; the viewer's token gets the same scene and panel
but the server drops every message from it that could change them (see `viewer_may_send`). No viser import.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import re
import secrets
from dataclasses import dataclass, field
from enum import StrEnum

from slrs import SlrsError

PREFIX = "/t/"  # a page's path: PREFIX + token + "/"
TOKEN_RE = re.compile(r"[A-Za-z0-9_-]{8,128}")
# What a viewer's page may send: its own camera (the server stores it per page, and the presenter's camera is
# pushed over it while following), a render it was asked for, and acknowledgements of a download. Anything else
# (GUI values and clicks, drags, scene clicks, uploads, share requests, ...) is refused.
VIEWER_MESSAGES = frozenset({"ViewerCameraMessage", "GetRenderResponseMessage", "FileTransferPartAck"})


class Role(StrEnum):
    """What a connection may do."""

    PRESENTER = "presenter"
    VIEWER = "viewer"


def viewer_token_for(token: str) -> str:
    """The viewer token that goes with a presenter token set by `--token`: the first 32 hex digits of
    HMAC-SHA256(key = the token, message = "slrs viewer"), so it can be worked out from the token alone and not
    the other way round."""
    return hmac.new(token.encode(), b"slrs viewer", hashlib.sha256).hexdigest()[:32]


def check_token(token: str) -> str:
    """A `--token` value, or an SlrsError saying why it cannot be one."""
    if not TOKEN_RE.fullmatch(token):
        raise SlrsError(f"--token: {token[:40]!r} is not a token: 8 to 128 letters, digits, '-' or '_'")
    return token


def is_loopback(host: str) -> bool:
    """True for an address only this machine can reach (127.0.0.0/8, ::1, localhost)."""
    name = host.strip("[]").lower()
    if name == "localhost" or name.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(name).is_loopback
    except ValueError:
        return False


@dataclass
class Access:
    """The two tokens of one server, and the GUI controls a viewer may still use (its own follow switch)."""

    presenter: str
    viewer: str
    viewer_controls: set[str] = field(default_factory=set)  # GUI element ids a viewer's page may change
    refused: int = 0  # messages dropped from viewers (read by tests and the log)

    def role_of(self, path: str) -> Role | None:
        """The role a request path's token grants, None for a path without a valid token."""
        token = token_of(path)
        if token is None:
            return None
        if hmac.compare_digest(token, self.presenter):
            return Role.PRESENTER
        if hmac.compare_digest(token, self.viewer):
            return Role.VIEWER
        return None

    def url_path(self, role: Role) -> str:
        return f"{PREFIX}{self.presenter if role is Role.PRESENTER else self.viewer}/"

    def viewer_may_send(self, message_type: str, gui_id: str | None = None) -> bool:
        """Whether a message of this type (from a viewer) may reach the workbench: a GUI update only for the
        viewer's own controls."""
        if message_type == "GuiUpdateMessage":
            return gui_id is not None and gui_id in self.viewer_controls
        return message_type in VIEWER_MESSAGES


def token_of(path: str) -> str | None:
    """The token in a request path `/t/TOKEN[/rest][?query]`, None if the path carries none."""
    path = path.partition("?")[0]
    if not path.startswith(PREFIX):
        return None
    token = path[len(PREFIX):].partition("/")[0]
    return token if TOKEN_RE.fullmatch(token) else None


def strip_token(path: str) -> str:
    """The path viser serves for a tokened path: `/t/TOKEN/index.html?x` -> `/index.html?x`."""
    if token_of(path) is None:
        return path
    rest = path[len(PREFIX):]
    i = min((j for j in (rest.find("/"), rest.find("?")) if j >= 0), default=len(rest))
    tail = rest[i:]
    return tail if tail.startswith("/") else "/" + tail


def make_access(host: str, token: str | None) -> Access | None:
    """The tokens a server on `host` needs: none on a loopback address unless `token` is given; otherwise the
    presenter's is `token` (its viewer token derived from it) or, without one, both are fresh random tokens."""
    if token is None and is_loopback(host):
        return None
    if token is not None:
        return Access(check_token(token), viewer_token_for(token))
    return Access(secrets.token_urlsafe(24), secrets.token_urlsafe(24))
