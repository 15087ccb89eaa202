"""`slrs bench motions`: one plan's raw, shortcut, smoothed (and OMPL's) motions, measured and re-checked."""

from __future__ import annotations

import math

import pytest

from slrs.bench.motions import _ompl, measure, summary
from slrs.rearrange.timing import arm_limits


def _row(ws, spite, mods=None):
    vmax, amax = arm_limits(ws)
    row = measure(ws, spite, 3, 3, math.inf, vmax, amax, mods, max_expansions=2000)
    assert row is not None
    return row


@pytest.mark.slow
def test_a_plan_s_motions_get_shorter_and_faster_and_stay_free(ws, spite) -> None:
    row = _row(ws, spite)
    assert row["shortcut_free"] and row["smoothed_free"] and row["raw_free"] and row["errors"] == 0
    assert row["bound_length"] <= row["smoothed_length"] <= row["shortcut_length"] + 1e-9 < row["raw_length"]
    assert row["smoothed_timed_free"] and row["shortcut_timed_free"] and row["raw_timed_free"]
    assert row["smoothed_duration"] < row["raw_duration"]
    assert row["raw_constant_vlim_duration"] < row["raw_duration"]  # no acceleration limit: the fastest, unrealisable
    s = summary([row], ompl=False)
    assert s["plans"] == 1 and s["free"] == {"raw": 1, "shortcut": 1, "smoothed": 1}
    assert s["timed_free"] == {"raw": 1, "shortcut": 1, "smoothed": 1}
    assert s["bound_over_raw_length"] == pytest.approx(row["bound_length"] / row["raw_length"])
    assert s["smoothed_over_raw_length"] == pytest.approx(row["smoothed_length"] / row["raw_length"])


@pytest.mark.slow
def test_ompl_simplifies_the_same_motions_with_the_same_checker(ws, spite) -> None:
    mods = _ompl()
    if isinstance(mods, str):
        pytest.skip(mods)
    row = _row(ws, spite, mods)
    assert row["ompl_free"] and row["ompl_checks"] > 0
    assert row["ompl_length"] < row["raw_length"]
