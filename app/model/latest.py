"""Drag coalescing: process only the newest of a stream of values, one at a time.

viser runs sync callbacks on a thread pool, so drag updates can arrive out of
order and faster than SPITE can follow. `Latest` keeps only the newest value
per key (per dragged object) and processes them on one worker thread: stale
poses are dropped, never queued, and a final value (a drag's end) is never
dropped, so a drop always lands even when other objects' updates keep coming.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


class Latest(Generic[T]):
    """Run `fn` on the newest submitted value of each key, one at a time, on a daemon thread.

    Values are coalesced per `key` (one object's drag never replaces another's), and a value submitted
    with `final=True` (a drag end) is never replaced: it is processed after what came before it. Keys
    take turns, so a busy key does not starve the others.
    """

    def __init__(self, fn: Callable[[T], None], name: str = "latest") -> None:
        self._fn = fn
        self._pending: dict[object, list[tuple[T, bool]]] = {}  # per key, oldest first; only the last may be non-final
        self._busy = False
        self._cond = threading.Condition()
        self.processed = 0
        self.dropped = 0  # values replaced before they were processed
        threading.Thread(target=self._loop, name=name, daemon=True).start()

    def submit(self, value: T, key: object = None, final: bool = False) -> None:
        """Make `value` the next one processed for `key`, replacing a non-final value of `key` still waiting."""
        with self._cond:
            queue = self._pending.setdefault(key, [])
            if queue and not queue[-1][1]:
                self.dropped += 1
                queue[-1] = (value, final)
            else:
                queue.append((value, final))
            self._cond.notify_all()

    def pending(self) -> int:
        """How many values wait to be processed."""
        with self._cond:
            return sum(len(q) for q in self._pending.values())

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until nothing is pending or running (tests and the benchmark use this)."""
        with self._cond:
            return self._cond.wait_for(lambda: not self._pending and not self._busy, timeout)

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: bool(self._pending))
                key = next(iter(self._pending))
                queue = self._pending.pop(key)
                value = queue.pop(0)[0]
                if queue:
                    self._pending[key] = queue  # to the back of the line: other keys are not starved
                self._busy = True
            try:
                self._fn(value)
            except Exception:  # a failing update must not kill the worker; the next one may succeed
                traceback.print_exc()
            finally:
                with self._cond:
                    self._busy = False
                    self.processed += 1
                    self._cond.notify_all()
