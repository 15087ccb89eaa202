"""Drag coalescing: process only the newest of a stream of values, one at a time.

viser runs sync callbacks on a thread pool, so drag updates can arrive out of
order and faster than SPITE can follow. `Latest` keeps only the newest value
and processes it on one worker thread: stale poses are dropped, never queued.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Latest(Generic[T]):
    """Run `fn` on the newest submitted value only, one at a time, on a daemon thread."""

    def __init__(self, fn: Callable[[T], None], name: str = "latest") -> None:
        self._fn = fn
        self._pending: T | None = None
        self._has = False
        self._busy = False
        self._cond = threading.Condition()
        threading.Thread(target=self._loop, name=name, daemon=True).start()

    def submit(self, value: T) -> None:
        """Make `value` the next one processed, replacing any value still waiting."""
        with self._cond:
            self._pending, self._has = value, True
            self._cond.notify_all()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until nothing is pending or running (tests and the benchmark use this)."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._has and not self._busy, timeout)

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._has)
                value, self._pending, self._has = self._pending, None, False
                self._busy = True
            try:
                self._fn(value)  # type: ignore[arg-type]
            except Exception:  # a failing update must not kill the worker; the next one may succeed
                traceback.print_exc()
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()
