"""The Solver tab: algorithm and budget, Step / Next candidate / Run / Reset, the tree legend, the run's
statistics and event log, and the LRS vs sLRS comparison plot."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import plotly.graph_objects as go
import viser
from plotly.subplots import make_subplots
from slrs_app.model.compare import run_both
from slrs_app.model.session import SolverSession
from slrs_app.panels.common import guarded, legend_box, swatch
from slrs_app.panels.compare import CompareSection, build_compare_section
from slrs_app.panels.timeline import TimelineSection, build_timeline_section
from slrs_app.views.tree import SHAPE_OF, STATUS_COLORS

from slrs import ALGORITHMS, REACHABILITY_MODES, STRATEGIES, Stats, strategy_help
from slrs.drawing import CANDIDATE, EXPANDED, MOTION_PRUNED, OPEN, PERTURBATION, REACH_PRUNED, SPITE_PRUNED, VALIDATED

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench

TREE_STATUS_TEXT: dict[str, str] = {
    OPEN: "open (not expanded yet)", EXPANDED: "expanded", REACH_PRUNED: "reachability-pruned",
    MOTION_PRUNED: "motion-pruned (a motion failed)",
    SPITE_PRUNED: "SPITE-pruned (sLRS: its motions are known to fail; not validated)", CANDIDATE: "on a candidate plan",
    VALIDATED: "validated (motions checked)", PERTURBATION: "perturbation (object to a buffer)"}
ALGORITHM_COLORS = {"lrs": "#8c8c8c", "slrs": "#1f77b4"}
METRICS = (("motion_validations", "edge checks"), ("candidates", "candidate plans"),
           ("motion_prunes", "motion prunes"), ("total_s", "time (s)"))
LOG_SHOWN = 15  # newest event-log lines shown
SCENE_DEFAULT = "scene default"  # the Reachability dropdown's entry for the scene's own [planner] reachability
STRATEGY_HINT = f"how objects get out of each other's way: {strategy_help()}"
REACHABILITY_HINT = ("reachability constraints: approach (the whole pre-grasp to grasp approach must be free) or "
                     "grasp (the paper's: only the grasp configuration; the approach is left to motion validation)")


@dataclass
class SolverTab:
    algorithm: viser.GuiDropdownHandle
    solver_seed: viser.GuiNumberHandle
    budget: viser.GuiNumberHandle
    step_btn: viser.GuiButtonHandle
    next_btn: viser.GuiButtonHandle
    run_btn: viser.GuiButtonHandle
    reset_btn: viser.GuiButtonHandle
    tree_legend: viser.GuiHtmlHandle
    stats_md: viser.GuiMarkdownHandle
    log_md: viser.GuiMarkdownHandle
    compare_folder: viser.GuiFolderHandle
    compare_btn: viser.GuiButtonHandle
    # Added with the first result: a plot element makes every page load plotly.js, slowing it by seconds.
    compare_plot: viser.GuiPlotlyHandle | None = None
    strategy: viser.GuiDropdownHandle | None = None
    reachability: viser.GuiDropdownHandle | None = None
    timeline: TimelineSection | None = None
    compare: CompareSection | None = None  # LRS and sLRS side by side


SHAPE_SYMBOLS = {"sphere": "&#9679;", "cube": "&#9632;", "diamond": "&#9670;", "cross": "&#10006;", "cone": "&#9650;"}


def tree_legend_html() -> str:
    """Legend of the search tree's node statuses, by colour and shape (click a node to preview it)."""
    rows = [f"{swatch(rgb, SHAPE_SYMBOLS[SHAPE_OF.get(status, 'sphere')])} {TREE_STATUS_TEXT.get(status, status)}"
            for status, rgb in STATUS_COLORS.items()]
    return legend_box(["<b>Search tree</b> (beside the shelf; labels: the action into a node; click a node for its "
                       "arrangement and details; yellow halo: changed in the last steps)", *rows])


def stats_markdown(s: Stats | None) -> str:
    """The paper's Table I counters (and a few more) as a markdown table."""
    if s is None:
        return "_no run yet: Step, Next candidate or Run_"
    rows = [("solved", "yes" if s.solved else ("no: " + s.reason if s.reason else "not yet")),
            ("strategy, reachability", f"{s.strategy}, {s.reachability}"),
            ("reachability prunes", s.reachability_prunes), ("motion prunes", s.motion_prunes),
            ("SPITE prunes (known to fail)", s.spite_prunes), ("perturbations", s.perturbations),
            ("candidate plans", s.candidates),
            ("motion validations (edge checks)", s.motion_validations), ("roadmap queries", s.roadmap_queries),
            ("expansions", s.expansions), ("tree nodes", s.nodes), ("plan length", plan_length_text(s)),
            ("motion time (s)", f"{s.motion_s:.2f}"), ("total time (s)", f"{s.total_s:.2f}")]
    return "| metric | value |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)


def plan_length_text(s: Stats) -> str:
    """The plan's length against what no plan can beat: the lower bound, and the proven optimum when known."""
    if not s.solved:
        return f"- (lower bound {s.lower_bound})"
    text = f"{s.plan_length} (lower bound {s.lower_bound}"
    if s.task_optimum:
        same = s.plan_length == s.task_optimum
        text += ", the shortest possible" if same else f", shortest possible {s.task_optimum}"
    if s.shortened:
        text += f"; first plan {s.first_plan_length}"
    return text + ")"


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


def build_solver_tab(gui: viser.GuiApi, bench: Workbench) -> SolverTab:
    """The Solver tab's controls, bound to the workbench's solver session."""
    c, g = bench.session, guarded(bench.notify)
    algorithm = gui.add_dropdown("Algorithm", tuple(reversed(ALGORITHMS)), initial_value=c.algorithm)  # sLRS first
    strategy = gui.add_dropdown("Strategy", STRATEGIES, initial_value=c.strategy,
                                hint=STRATEGY_HINT)
    reachability = gui.add_dropdown("Reachability", (SCENE_DEFAULT, *REACHABILITY_MODES),
                                    initial_value=c.reachability or SCENE_DEFAULT, hint=REACHABILITY_HINT)
    solver_seed = gui.add_number("Solver seed", c.seed, step=1)
    budget = gui.add_number("Budget (s)", c.budget_s, min=1.0, step=1.0)
    step_btn = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="one solver event")
    next_btn = gui.add_button("Next candidate plan", icon=viser.Icon.PLAYER_SKIP_FORWARD)
    run_btn = gui.add_button("Run to end", icon=viser.Icon.PLAYER_PLAY)
    reset_btn = gui.add_button("Reset", icon=viser.Icon.REFRESH, color="gray")
    with gui.add_folder("Search timeline"):
        timeline = build_timeline_section(gui, bench)
    tree_legend = gui.add_html(tree_legend_html())
    stats_md = gui.add_markdown(stats_markdown(None))
    with gui.add_folder("Event log", expand_by_default=False):
        log_md = gui.add_markdown("")
    with gui.add_folder("LRS vs sLRS", expand_by_default=False) as compare_folder:
        compare_btn = gui.add_button("Compare on this problem", icon=viser.Icon.CHART_BAR,
                                     hint="run LRS and sLRS with the solver seed; step their trees side by side")
        compare = build_compare_section(gui, bench)
    tab = SolverTab(algorithm, solver_seed, budget, step_btn, next_btn, run_btn, reset_btn, tree_legend, stats_md,
                    log_md, compare_folder, compare_btn, timeline=timeline, compare=compare, strategy=strategy,
                    reachability=reachability)

    def settings() -> None:
        c.algorithm = algorithm.value
        c.strategy = strategy.value
        c.reachability = None if reachability.value == SCENE_DEFAULT else reachability.value
        c.seed = int(solver_seed.value)
        c.budget_s = float(budget.value)

    def changed(_: viser.GuiEvent) -> None:  # another algorithm, strategy, tables, seed or budget: a fresh session
        c.reset()
        settings()

    for h in (algorithm, strategy, reachability, solver_seed, budget):
        h.on_update(changed)

    def advance(action: Callable[[], object]) -> Callable[[viser.GuiEvent], None]:
        def run(event: viser.GuiEvent) -> None:
            settings()
            if bench.side_by_side:  # stepping the solver: its own tree comes back (the pair is kept)
                bench.set_side_by_side(False)
            action()
        return g(run)

    step_btn.on_click(advance(c.step))
    next_btn.on_click(advance(c.next_candidate))
    run_btn.on_click(advance(c.run_in_background))

    @reset_btn.on_click
    def _(_: viser.GuiEvent) -> None:
        c.reset()

    @compare_btn.on_click
    @g
    def _(event: viser.GuiEvent) -> None:
        problem = bench.editor.solver_problem()
        compare_btn.disabled = True
        note = None if event.client is None else event.client.add_notification(
            "Comparing LRS and sLRS", problem.describe(), loading=True, with_close_button=False)

        generation = bench.edits

        def work() -> None:
            try:
                mode = None if reachability.value == SCENE_DEFAULT else reachability.value
                run = run_both(bench.editor.ws, problem, float(budget.value), int(solver_seed.value), strategy.value,
                               mode)
                results = run.stats
                if bench.edits == generation:  # (an edit meanwhile: the runs belong to the old problem)
                    bench.set_paired(run)
                if tab.compare_plot is None:
                    with compare_folder:
                        tab.compare_plot = gui.add_plotly(compare_figure(results), aspect=1.2)
                else:
                    tab.compare_plot.figure = compare_figure(results)
            finally:
                compare_btn.disabled = False
                if note is not None:
                    note.remove()

        threading.Thread(target=work, name="slrs-compare", daemon=True).start()

    return tab


def refresh_solver_tab(tab: SolverTab, session: SolverSession) -> None:
    """Statistics, event log and which buttons can be pressed, after a step of the session (or a reset)."""
    tab.stats_md.content = stats_markdown(session.stats())
    tab.log_md.content = "\n".join(f"- {line}" for line in session.log[-LOG_SHOWN:][::-1]) or "_empty_"
    for h in (tab.next_btn, tab.run_btn):
        h.disabled = session.running or session.finished
    # Scrubbed back on the timeline, Step walks forward through the recorded steps, finished run or not.
    tab.step_btn.disabled = session.running or (session.finished and session.cursor is None)
