"""argparse types shared by the commands: bounded counts and seeds, time budgets, days, speeds.

Each refuses a bad value with one line naming it (argparse prints it and exits with status 2).
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from importlib import import_module

REACHABILITY_CHOICES = ("approach", "grasp")  # slrs.rearrange.constraints.REACHABILITY_MODES


def lazy(target: str) -> Callable[[argparse.Namespace], int]:
    """`module:function`, imported only when the subcommand runs (keeps `slrs --help` fast)."""
    mod, _, fn = target.partition(":")
    return lambda args: getattr(import_module(mod), fn)(args)


def count(lo: int, hi: int) -> Callable[[str], int]:
    """argparse type: an integer in lo..hi (counts, seeds, worker numbers)."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text[:40]!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be {lo}..{hi}, not {v}")
        return v
    return parse


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of {what}: {text[:40]!r}") from None


def seconds(text: str) -> float:
    """argparse type: a finite, positive time budget in seconds (`nan` used to remove the limit)."""
    v = _number(text, "seconds")
    if not math.isfinite(v) or v <= 0 or v > 1e6:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds in (0, 1e6], not {text[:40]!r}")
    return v


SEED = count(0, 2**32 - 1)


def days(text: str) -> float:
    """argparse type: a finite number of days, >= 0."""
    d = _number(text, "days")
    if not d >= 0 or d == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number of days >= 0, got {text!r}")
    return d


def speed(text: str) -> float:
    """argparse type: a finite joint speed in rad/s, > 0."""
    v = _number(text, "rad/s")
    if not (0 < v <= 100):  # also refuses nan
        raise argparse.ArgumentTypeError(f"must be a speed in (0, 100] rad/s, not {text[:40]!r}")
    return v


def acceleration(text: str) -> float:
    """argparse type: a finite joint acceleration in rad/s^2, > 0."""
    v = _number(text, "rad/s^2")
    if not (0 < v <= 1000):  # also refuses nan
        raise argparse.ArgumentTypeError(f"must be an acceleration in (0, 1000] rad/s^2, not {text[:40]!r}")
    return v
