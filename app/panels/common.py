"""What every tab uses: colour swatches for legends, turning refused actions into notifications, and scripts run
in every page."""

from __future__ import annotations

from collections.abc import Callable
from functools import wraps

import viser

from slrs import SlrsError

Notify = Callable[..., None]  # Workbench.notify(title, body, client, color=...)
GuiCallback = Callable[[viser.GuiEvent], None]


def run_on_every_page(server: viser.ViserServer, source: str) -> None:
    """Run a script (JavaScript) in every page that connects, now or later."""
    from viser._messages import RunJavascriptMessage  # viser 1.1.1 has no public call to run a page script

    @server.on_client_connect
    def _(client: viser.ClientHandle) -> None:
        client.gui._websock_interface.queue_message(RunJavascriptMessage(source=source))


def swatch(rgb: tuple[int, int, int], symbol: str = "&#9632;") -> str:
    """A coloured square (or another symbol) for an HTML legend row."""
    return f'<span style="color:#{rgb[0]:02x}{rgb[1]:02x}{rgb[2]:02x};font-size:1.3em">{symbol}</span>'


def legend_box(rows: list[str]) -> str:
    """Legend rows as one small HTML block."""
    return '<div style="font-size:0.85em;line-height:1.5;padding:0 0.5em">' + "<br>".join(rows) + "</div>"


def guarded(notify: Notify) -> Callable[[GuiCallback], GuiCallback]:
    """Decorator: a callback's SlrsError becomes a red notification to the tab that caused it."""
    def wrap(fn: GuiCallback) -> GuiCallback:
        @wraps(fn)
        def inner(event: viser.GuiEvent) -> None:
            try:
                fn(event)
            except SlrsError as e:
                notify("Refused", str(e), event.client, color="red")
        return inner
    return wrap
