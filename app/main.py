"""`slrs app [SCENE] [--host H] [--port P] [--token T]`: serve the workbench until Ctrl-C.

Imported by every `slrs` invocation (the CLI loads its plugins to build the
parser), so viser and the workbench are imported only when `app` runs.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import viser
    from slrs_app.workbench import Workbench

    from slrs import ProgressFn


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `app` subcommand to the `slrs` CLI (called through the `slrs.commands` entry point)."""
    p = subparsers.add_parser("app", help="open the viser workbench in the browser")
    p.add_argument("scene", nargs="?", default=None, help="scene file or bundled scene name (default shelf_3x6)")
    p.add_argument("--host", default="127.0.0.1", help="interface to serve on (default 127.0.0.1)")
    p.add_argument("--port", type=port_number, default=8080, help="port (default 8080; the next free one if busy)")
    p.add_argument("--token", type=token_arg, default=None,
                   help="the presenter's token (8-128 of A-Z a-z 0-9 - _); a --host other than loopback needs "
                        "tokens and gets random ones without this; the viewer token is derived from it")
    p.set_defaults(func=cmd_app)
    from slrs_app.record import register as register_record

    register_record(subparsers)


def port_number(text: str) -> int:
    """argparse type for --port: an integer 0..65535 (0 = any free port); anything else is a usage error."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--port must be an integer 0..65535, not {text!r}") from None
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"--port must be 0..65535, not {port}")
    return port


def token_arg(text: str) -> str:
    """argparse type for --token: letters, digits, '-' and '_', 8 to 128 of them."""
    from slrs_app.model.access import TOKEN_RE

    if not TOKEN_RE.fullmatch(text):
        raise argparse.ArgumentTypeError(f"--token must be 8 to 128 letters, digits, '-' or '_', not {text[:40]!r}")
    return text


def reachable_address(host: str) -> str:
    """An address to print for `host`: itself, or for a wildcard (0.0.0.0, ::, '') this machine's address on the
    network (the one a connection outwards would leave from; nothing is sent), else 127.0.0.1."""
    import socket

    if host not in ("0.0.0.0", "", "::"):
        return f"[{host}]" if ":" in host else host
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: a UDP connect only picks the route
            return str(s.getsockname()[0])
    except OSError:
        return "127.0.0.1"


def check_host(host: str) -> None:
    """Fail before serving (and never hang) when `host` cannot be resolved to an address to bind."""
    import socket

    from slrs import SlrsError

    if len(host) > 253:
        raise SlrsError(f"--host: {host[:40]!r}... is not a host name (longer than 253 characters)")
    try:
        socket.getaddrinfo(host or None, None, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, ValueError) as e:
        raise SlrsError(f"--host: cannot resolve {host!r} ({e})") from None


def page_progress(server: viser.ViserServer) -> tuple[ProgressFn, Callable[[], None]]:
    """A ProgressFn that drives a progress bar and a stage line in the page, and a function removing them."""
    server.gui.set_panel_label("slrs workbench")
    text = server.gui.add_markdown("**Loading the workspace...**")
    bar = server.gui.add_progress_bar(0.0, animated=True)

    def progress(stage: str, done: int, total: int) -> None:
        text.content = f"**{stage}** ({done}/{total})"
        bar.value = 100.0 * done / max(total, 1)  # type: ignore[misc]  # viser 1.1.1: mypy misses the setter

    def remove() -> None:
        bar.remove()
        text.remove()

    return progress, remove


def serve(scene: str | None = None, host: str = "127.0.0.1", port: int = 8080,
          token: str | None = None) -> tuple[viser.ViserServer, Workbench]:
    """Start the server, load (or build) the workspace with progress in the page and the terminal, then build the
    workbench. Beyond loopback (or with `token`), print the presenter's and the viewer's URLs with their tokens."""
    from slrs import SlrsError, TqdmProgress, load_workspace, require

    require("app", "slrs app")
    from slrs_app.model.access import Role, make_access
    from slrs_app.origin import origin_checked_server
    from slrs_app.workbench import Workbench

    check_host(host)
    if not 0 <= port <= 65535:
        raise SlrsError(f"port must be 0..65535, not {port}")
    access = make_access(host, token)
    server = origin_checked_server(host=host, port=port, access=access, verbose=False)
    base = f"http://{reachable_address(host)}:{server.get_port()}"
    if access is None:
        print(f"slrs workbench: {base}", flush=True)
    else:
        print(f"slrs workbench, presenter (edits and runs): {base}{access.url_path(Role.PRESENTER)}", flush=True)
        print(f"slrs workbench, viewer (follows, view only): {base}{access.url_path(Role.VIEWER)}", flush=True)
    in_page, remove = page_progress(server)
    terminal = TqdmProgress()

    def progress(stage: str, done: int, total: int) -> None:
        in_page(stage, done, total)
        terminal(stage, done, total)

    try:
        ws = load_workspace(scene, progress=progress)
        bench = Workbench(server, ws, progress=progress, access=access)
    except BaseException:
        server.stop()
        raise
    finally:
        terminal.close()
        remove()
    return server, bench


def cmd_app(args: argparse.Namespace) -> int:
    """Serve the workbench on `args.scene` until interrupted."""
    server, _ = serve(args.scene, args.host, args.port, args.token)
    print("serving; press Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(3600.0)
    except KeyboardInterrupt:
        return 0
    finally:
        server.stop()


def main(argv: list[str] | None = None) -> int:
    """`python -m slrs_app.main [SCENE] [--host H] [--port P]`: the same as `slrs app ...`."""
    from slrs import cli_main

    return cli_main(["app", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
