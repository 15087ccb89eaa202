"""Tokens and roles (app/model/access.py) and the request check that uses them (app/origin.py), without a browser:
which hosts need tokens, how the viewer token follows from --token, which paths carry which role, which messages
a viewer may send, and that a request without a valid token is refused before viser sees it."""

from __future__ import annotations

import pytest
from slrs_app.main import reachable_address, token_arg
from slrs_app.model.access import (
    Access,
    Role,
    check_token,
    is_loopback,
    make_access,
    strip_token,
    token_of,
    viewer_token_for,
)
from slrs_app.origin import NO_TOKEN, _checked, role_of_connection

from slrs import SlrsError


@pytest.mark.parametrize(("host", "loop"), [("127.0.0.1", True), ("127.1.2.3", True), ("::1", True),
                                            ("localhost", True), ("0.0.0.0", False), ("", False), ("::", False),
                                            ("192.168.1.5", False), ("example.org", False)])
def test_only_loopback_hosts_go_without_tokens(host: str, loop: bool) -> None:
    assert is_loopback(host) is loop
    access = make_access(host, None)
    assert (access is None) is loop
    if access is not None:
        assert access.presenter != access.viewer and token_of(access.url_path(Role.VIEWER)) == access.viewer
        assert make_access(host, None).presenter != access.presenter  # random each time


def test_a_given_token_is_the_presenters_and_the_viewer_token_is_derived_from_it() -> None:
    a = make_access("127.0.0.1", "lecture-2026")  # a token asks for tokens even on loopback
    assert a is not None and a.presenter == "lecture-2026"
    assert a.viewer == viewer_token_for("lecture-2026") != viewer_token_for("lecture-2027")
    assert len(a.viewer) == 32 and a.viewer == make_access("0.0.0.0", "lecture-2026").viewer
    for bad in ("short", "has space in it", "x" * 129, "semi;colon!", ""):
        with pytest.raises(SlrsError, match="--token"):
            check_token(bad)
        with pytest.raises(Exception, match="--token must be"):
            token_arg(bad)


def test_paths_carry_roles_and_viewers_may_send_only_their_own_messages() -> None:
    a = Access("presenter-token", "viewer-token-1")
    assert a.role_of("/t/presenter-token/") is Role.PRESENTER
    assert a.role_of("/t/presenter-token") is Role.PRESENTER  # the websocket (viser drops the slash)
    assert a.role_of("/t/viewer-token-1/?x=1") is Role.VIEWER
    for path in ("/", "/?token=presenter-token", "/t/", "/t/presenter-tokenX/", "/t/presenter-toke/",
                 "/presenter-token/", "/t/../t/presenter-token/"):
        assert a.role_of(path) is None, path
    assert strip_token("/t/viewer-token-1/") == "/"
    assert strip_token("/t/viewer-token-1") == "/"
    assert strip_token("/t/viewer-token-1/assets/x.js?v=2") == "/assets/x.js?v=2"
    assert strip_token("/t/viewer-token-1?x") == "/?x"
    assert a.viewer_may_send("ViewerCameraMessage")
    for t in ("GuiUpdateMessage", "TransformControlsUpdateMessage", "TransformControlsDragStartMessage",
              "SceneNodeClickMessage", "ScenePointerMessage", "FileTransferStartUpload", "FileTransferPart",
              "GuiFormSubmitMessage", "GuiButtonHoldMessage", "ShareUrlRequest", "CommandTriggerMessage"):
        assert not a.viewer_may_send(t, "some-id"), t
    a.viewer_controls.add("follow-id")
    assert a.viewer_may_send("GuiUpdateMessage", "follow-id") and not a.viewer_may_send("GuiUpdateMessage", "x")


class _Headers(dict):
    def get(self, k: str, d: object = None) -> object:
        return next((v for kk, v in self.items() if kk.lower() == k.lower()), d)


class _Connection:
    def respond(self, status: object, body: str) -> tuple[object, str]:
        return status, body


def test_requests_without_a_valid_token_are_refused_before_viser_sees_them() -> None:
    import dataclasses

    a = Access("presenter-token", "viewer-token-1")
    seen: list[str] = []

    @dataclasses.dataclass
    class Req:
        path: str
        headers: _Headers

    check = _checked(lambda c, r: seen.append(r.path), "0.0.0.0", a)
    for path in ("/", "/t/wrong-token-9/", "/index.html"):
        c = _Connection()
        status, body = check(c, Req(path, _Headers({"Host": "10.0.0.5:8080"})))
        assert int(status) == 403 and body == f"refused: {NO_TOKEN}\n"
    assert seen == []
    c = _Connection()
    check(c, Req("/t/viewer-token-1", _Headers({"Host": "10.0.0.5:8080", "Upgrade": "websocket",
                                                "Origin": "http://10.0.0.5:8080"})))
    assert seen == ["/"] and role_of_connection(c) is Role.VIEWER
    # The Origin check still comes first: a good token from another page's origin is refused.
    status, body = check(_Connection(), Req("/t/presenter-token", _Headers(
        {"Host": "10.0.0.5:8080", "Upgrade": "websocket", "Origin": "http://evil.example"})))
    assert int(status) == 403 and "Origin" in body
    assert reachable_address("192.168.1.5") == "192.168.1.5" and reachable_address("::1") == "[::1]"
