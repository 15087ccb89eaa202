"""Debounce (slrs_app.model.debounce): one call, a delay after the last poke of a burst; held back while not ready."""

from __future__ import annotations

import threading
import time

from slrs_app.model.debounce import Debounce


def test_a_burst_of_pokes_makes_one_call_after_the_last() -> None:
    times: list[float] = []
    d = Debounce(lambda: times.append(time.monotonic()), delay_s=0.2)
    for _ in range(5):
        before = time.monotonic()  # read before the poke: the delay runs from a moment inside poke()
        d.poke()
        time.sleep(0.05)
    assert d.wait_idle(5.0)
    assert len(times) == 1 and times[0] - before >= 0.2 - 1e-9  # float rounding only


def test_the_call_waits_until_ready() -> None:
    ready = threading.Event()
    calls: list[bool] = []
    d = Debounce(lambda: calls.append(ready.is_set()), delay_s=0.05, ready=ready.is_set)
    d.poke()
    time.sleep(0.4)
    assert calls == []  # due several times, never ready
    ready.set()
    deadline = time.monotonic() + 5.0
    while not calls and time.monotonic() < deadline:
        time.sleep(0.01)
    assert calls == [True]
    assert d.wait_idle(5.0)


def test_a_failing_call_does_not_stop_later_ones(capsys) -> None:
    calls: list[int] = []

    def fn() -> None:
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("boom")

    d = Debounce(fn, delay_s=0.02)
    d.poke()
    assert d.wait_idle(5.0)
    d.poke()
    assert d.wait_idle(5.0)
    assert len(calls) == 2 and "boom" in capsys.readouterr().err
