"""Small state objects of the workbench: the coalescing worker and the editable problem.

viser runs sync callbacks on a thread pool, so drag updates can arrive out of
order and faster than SPITE can follow. `Latest` keeps only the newest value
and processes it on one worker thread: stale poses are dropped, never queued.
"""

from __future__ import annotations

import threading
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import numpy as np

T = TypeVar("T")


class Latest(Generic[T]):
    """Run `fn` on the newest submitted value only, one at a time, on a daemon thread."""

    def __init__(self, fn: Callable[[T], None], name: str = "latest") -> None:
        self._fn = fn
        self._pending: T | None = None
        self._has = False
        self._busy = False
        self._cond = threading.Condition()
        self.processed = 0
        self.dropped = 0
        threading.Thread(target=self._loop, name=name, daemon=True).start()

    def submit(self, value: T) -> None:
        with self._cond:
            if self._has:
                self.dropped += 1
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
                    self.processed += 1
                    self._cond.notify_all()


@dataclass
class Layout:
    """The editable problem: object names, where each stands now (centre), and each one's goal placement."""

    names: list[str]
    centres: dict[str, np.ndarray]
    goals: dict[str, int | None]
    placement_of: dict[str, int | None] = field(default_factory=dict)  # None while off the placement grid

    def overlapping(self, centre: np.ndarray, min_gap: float, exclude: str | None = None) -> str | None:
        """The first object (but `exclude`) whose centre is closer than `min_gap` to `centre` on the board, or None."""
        for n in self.names:
            if n != exclude and np.linalg.norm(self.centres[n][:2] - centre[:2]) < min_gap:
                return n
        return None

    def others(self, name: str) -> np.ndarray:
        """Centres (M, 3) of every object but `name`."""
        rest = [self.centres[n] for n in self.names if n != name]
        return np.array(rest).reshape(-1, 3)
