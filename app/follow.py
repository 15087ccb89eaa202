"""Presenter and followers: viewers' pages follow what the presenter shows (the step, the camera, and whatever else a
panel publishes, such as a lesson stop) unless they detach.

The scene and the panel are one for every page (viser keeps them server-wide), so a viewer sees the presenter's
step, tree and shelf as they change. What is per page is the camera and per-page state a panel chooses to show:
those go through `Followers.publish(key, value)`, which stores the latest value of each key and hands it to
every subscriber for every following viewer (and to a viewer that attaches again). A viewer's page gets a note
and one control of its own, *Follow the presenter*; the server accepts that control's changes from it and
refuses every other message that could change something (slrs_app.origin).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
from slrs_app.model.access import Access, Role
from slrs_app.origin import role_of_client

CAMERA = "camera"  # published key: the presenter's camera (position, look_at, up_direction, fov)
STEP = "step"  # published key: the timeline step the presenter shows (0-based, -1 for none)
LESSON = "lesson"  # published key: the lesson stop the presenter shows (StopState.to_dict(), None when closed)
VIEWER_NOTE = ("**Viewer**: you see what the presenter shows; this page cannot change the scene or run the "
               "solver. Untick *Follow the presenter* to move your own camera.")

Subscriber = Callable[[viser.ClientHandle, str, Any], None]


class Followers:
    """The pages of one server by role; publishes the presenter's shared state to the viewers that follow."""

    def __init__(self, server: viser.ViserServer, access: Access | None = None) -> None:
        self.server = server
        self.access = access
        self.shared: dict[str, Any] = {}  # key -> the latest published value
        self.subscribers: list[Subscriber] = [self._apply_camera]
        self.following: dict[int, bool] = {}  # viewer client id -> follows the presenter
        self._lock = threading.Lock()
        server.on_client_connect(self._connected)
        server.on_client_disconnect(self._disconnected)

    def role(self, client: viser.ClientHandle) -> Role:
        """The client's role (every page is the presenter's on a server without tokens)."""
        return Role.PRESENTER if self.access is None else role_of_client(self.server, client.client_id)

    def viewers(self) -> list[viser.ClientHandle]:
        """The connected viewers that follow the presenter."""
        clients = self.server.get_clients()
        return [clients[i] for i, on in list(self.following.items()) if on and i in clients]

    def subscribe(self, fn: Subscriber) -> Subscriber:
        """Call `fn(viewer, key, value)` for every published value, for each following viewer."""
        self.subscribers.append(fn)
        return fn

    def publish(self, key: str, value: Any) -> None:
        """The presenter's `key` is now `value`: keep it and pass it to every following viewer."""
        with self._lock:
            self.shared[key] = value
        for c in self.viewers():
            self._deliver(c, key, value)

    def audience(self) -> list[viser.ClientHandle]:
        """The pages that show what the presenter shows: the presenter's and the viewers that follow it."""
        following = {c.client_id for c in self.viewers()}
        return [c for c in self.server.get_clients().values()
                if c.client_id in following or self.role(c) is Role.PRESENTER]

    def _deliver(self, client: viser.ClientHandle, key: str, value: Any) -> None:
        for fn in list(self.subscribers):
            fn(client, key, value)

    def _disconnected(self, client: viser.ClientHandle) -> None:
        self.following.pop(client.client_id, None)

    def _connected(self, client: viser.ClientHandle) -> None:
        if self.role(client) is Role.PRESENTER:
            @client.camera.on_update
            def _(cam: viser.CameraHandle) -> None:
                self.publish(CAMERA, (tuple(cam.position), tuple(cam.look_at), tuple(cam.up_direction),
                                      float(cam.fov)))
            return
        client.gui.add_markdown(VIEWER_NOTE)
        follow = client.gui.add_checkbox("Follow the presenter", True,
                                         hint="untick to move your own camera; tick to follow again")
        if self.access is not None:
            self.access.viewer_controls.add(follow._impl.uuid)  # viser 1.1.1: the id its messages carry
        self.following[client.client_id] = True

        @follow.on_update
        def _(_: viser.GuiEvent) -> None:
            self.following[client.client_id] = bool(follow.value)
            if follow.value:  # back to the presenter: everything it published meanwhile
                self._catch_up(client)

        self._catch_up(client)

    def _catch_up(self, client: viser.ClientHandle) -> None:
        with self._lock:
            latest = dict(self.shared)
        for key, value in latest.items():
            self._deliver(client, key, value)

    @staticmethod
    def _apply_camera(client: viser.ClientHandle, key: str, value: Any) -> None:
        if key != CAMERA:
            return
        position, look_at, up, fov = value
        with client.atomic():
            client.camera.up_direction = np.asarray(up, float)
            client.camera.position = np.asarray(position, float)
            client.camera.look_at = np.asarray(look_at, float)
            client.camera.fov = fov
