"""Progress reporting that the terminal (tqdm) and the workbench (a progress bar) both plug into.

Long work calls `progress(stage, done, total)`; it never prints by itself.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

ProgressFn = Callable[[str, int, int], None]


def no_progress(stage: str, done: int, total: int) -> None:
    """The default: report nothing."""


class TqdmProgress:
    """One tqdm bar per stage, opened when the stage starts and closed when it ends."""

    def __init__(self, disable: bool = False) -> None:
        self._bar: Any = None  # a tqdm bar; tqdm is imported on first use
        self._stage: str | None = None
        self._disable = disable

    def __call__(self, stage: str, done: int, total: int) -> None:
        from tqdm import tqdm

        if stage != self._stage:
            self.close()
            self._stage = stage
            self._bar = tqdm(total=total, desc=stage, unit="", leave=True, disable=self._disable, dynamic_ncols=True)
        bar = self._bar
        if bar.total != total:
            bar.total = total
        bar.update(done - bar.n)
        if done >= total:
            self.close()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        self._bar = None
        self._stage = None
