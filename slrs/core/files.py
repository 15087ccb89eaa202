"""Reading the library's input files: bounded, with unreadable files reported as user errors."""

from __future__ import annotations

from pathlib import Path

from slrs.core.errors import SlrsError


def read_bounded(path: Path, limit: int, what: str, error: type[SlrsError] = SlrsError) -> bytes:
    """The first `limit + 1` bytes of a file (so the caller can tell a file over the limit from one at it).

    A file that cannot be read raises `error` ("PATH: cannot read the WHAT (reason)"), a one-line message for
    the CLI and the workbench rather than a traceback.
    """
    try:
        with Path(path).open("rb") as f:
            return f.read(limit + 1)
    except OSError as e:
        raise error(f"{path}: cannot read the {what} ({e.strerror})") from None
