"""Debounce: run a function once, a fixed delay after the last of a burst of pokes.

The workbench uses it to re-send where the objects are once the dragging stops (see
Workbench._settle): viser can lose one tab's copy of a pose when drags from several tabs
race, and a re-send after the burst, not during it, repairs every tab at the cost of one
small message per object.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable


class Debounce:
    """Call `fn` on a daemon thread `delay_s` after the last `poke()`; while `ready()` is False the call
    waits (it is tried again every `delay_s`). Pokes during the wait push the call further back."""

    def __init__(self, fn: Callable[[], None], delay_s: float, ready: Callable[[], bool] = lambda: True,
                 name: str = "debounce") -> None:
        self._fn, self._ready, self.delay_s = fn, ready, delay_s
        self._due: float | None = None
        self._running = False
        self._cond = threading.Condition()
        self.calls = 0
        threading.Thread(target=self._loop, name=name, daemon=True).start()

    def poke(self) -> None:
        """(Re)start the delay: `fn` runs `delay_s` from now unless poked again."""
        with self._cond:
            self._due = time.monotonic() + self.delay_s
            self._cond.notify_all()

    def wait_idle(self, timeout: float = 10.0) -> bool:
        """Block until no call is due or running (tests)."""
        with self._cond:
            return self._cond.wait_for(lambda: self._due is None and not self._running, timeout)

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._due is not None)
                assert self._due is not None
                left = self._due - time.monotonic()
                if left > 0:
                    self._cond.wait(left)
                    continue  # poked meanwhile, or the time has come: look again
                self._due, self._running = None, True
            try:
                if self._ready():
                    self._fn()
                    self.calls += 1
                else:
                    self.poke()
            except Exception:  # a failing call must not kill the thread; the next poke may succeed
                traceback.print_exc()
            finally:
                with self._cond:
                    self._running = False
                    self._cond.notify_all()
