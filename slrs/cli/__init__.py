"""The `slrs` command: build, plan, bench, and (through a plugin) app.

Every subcommand turns library errors (bad scene files, unconnectable roadmaps,
bad problems) into one clear line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from importlib.metadata import entry_points
from typing import NoReturn

from slrs.cli import bench, build, cache, plan


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (`slrs plan: error: argument --budget: ...`), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message.splitlines()[0] if message else ''}\n")


def _add_plugins(sub: argparse._SubParsersAction) -> None:
    """Subcommands registered by other installed packages (the workbench registers `app`)."""
    for ep in entry_points(group="slrs.commands"):
        try:
            register = ep.load()
        except ImportError as e:  # a broken plugin must not break the library's own commands
            print(f"slrs: plugin {ep.name!r} could not be loaded: {e}", file=sys.stderr)
            continue
        register(sub)


def parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="slrs", description="Semi-lazy rearrangement planning on a shelf.")
    sub = ap.add_subparsers(dest="command", required=True)
    for command in (build, plan, bench, cache):
        command.add_parser(sub)
    _add_plugins(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    from slrs.core.errors import USER_ERRORS

    try:
        args = parser().parse_args(argv)
    except SystemExit as e:  # usage errors and --help: the status argparse chose, also when called in-process
        return e.code if isinstance(e.code, int) else 2
    try:
        return int(args.func(args) or 0)
    except USER_ERRORS as e:
        print(f"slrs: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("slrs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
