"""LRS vs sLRS on the workbench's current problem, as a small-multiples bar chart.

Both run with their own SPITE (loaded from the cache), so the workbench's live
labels are untouched while the comparison runs in the background.
"""

from __future__ import annotations

import plotly.graph_objects as go
from plotly.subplots import make_subplots

from slrs.rearrange.events import Stats
from slrs.rearrange.problem import Problem
from slrs.rearrange.solver import Solver
from slrs.roadmap.workspace import Workspace

ALGORITHM_COLORS = {"lrs": "#8c8c8c", "slrs": "#1f77b4"}
METRICS = (("motion_validations", "edge checks"), ("candidates", "candidate plans"),
           ("motion_prunes", "motion prunes"), ("total_s", "time (s)"))


def compare(ws: Workspace, problem: Problem, budget_s: float, seed: int) -> dict[str, Stats]:
    """Final statistics of LRS and of sLRS on `problem`."""
    from slrs.spite.labels import Spite

    spite = Spite.build(ws)  # its own SPITE (from the cache), so the workbench's labels are untouched
    return {alg: Solver(ws, problem, alg, budget_s, seed, spite=spite).run().stats for alg in ("lrs", "slrs")}


def compare_figure(results: dict[str, Stats]) -> go.Figure:
    """One bar pair per metric, each with its own scale."""
    fig = make_subplots(rows=1, cols=len(METRICS), subplot_titles=[label for _, label in METRICS])
    for col, (field, _) in enumerate(METRICS, start=1):
        for alg, stats in results.items():
            fig.add_trace(go.Bar(x=[alg.upper()], y=[getattr(stats, field)], marker_color=ALGORITHM_COLORS[alg],
                                 name=alg.upper(), showlegend=False), row=1, col=col)
    solved = ", ".join(f"{a.upper()}: {'solved' if s.solved else 'failed'}" for a, s in results.items())
    title = f"LRS vs sLRS on this problem ({solved})"
    fig.update_layout(title=dict(text=title, font=dict(size=12)), margin=dict(l=20, r=10, t=60, b=20),
                      height=260, font=dict(size=10))
    fig.update_annotations(font_size=10)
    return fig
