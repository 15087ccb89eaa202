"""The exceptions that mean "your input is wrong" rather than "slrs has a bug".

The CLI and the workbench catch exactly these and show their message.
"""

from __future__ import annotations


class SlrsError(ValueError):
    """Base class of every user-facing slrs error."""


USER_ERRORS: tuple[type[BaseException], ...] = (SlrsError,)
