"""LRS vs sLRS on the edited problem (the Solver tab draws the result as a bar chart).

Both run with their own SPITE (loaded from the cache), so the workbench's live
labels are untouched while the comparison runs in the background.
"""

from __future__ import annotations

from slrs import Problem, Solver, Spite, Stats, Workspace

ALGORITHMS = ("lrs", "slrs")


def compare(ws: Workspace, problem: Problem, budget_s: float, seed: int) -> dict[str, Stats]:
    """Final statistics of LRS and of sLRS on `problem`."""
    spite = Spite.build(ws)  # its own SPITE (from the cache), so the workbench's labels are untouched
    return {alg: Solver(ws, problem, alg, budget_s, seed, spite=spite).run().stats for alg in ALGORITHMS}
