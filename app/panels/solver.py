"""The workbench's control panel: scene editing, roadmap legend and toggles, solver, replay.

Every control is server-scoped, so all tabs share one panel state; callbacks
catch `SlrsError` and show it as a notification to the tab that clicked.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from functools import wraps

import numpy as np
import viser
from slrs_app.compare import compare, compare_figure
from slrs_app.files import bundled_scene, initial_bundled, plan_download
from slrs_app.replay import Replay
from slrs_app.roadmap_view import BEST_PATH_SHOWN, LABEL_NAMES, SHOWN_COLORS
from slrs_app.solver_control import SolverControl
from slrs_app.tree_view import STATUS_COLORS
from slrs_app.workbench import Workbench

from slrs import bundled_scene_names, scene_from_bytes
from slrs.core.errors import SlrsError
from slrs.rearrange.events import Solved, Stats
from slrs.rearrange.solver import (
    CANDIDATE,
    EXPANDED,
    MOTION_PRUNED,
    OPEN,
    PERTURBATION,
    REACH_PRUNED,
    VALIDATED,
)
from slrs.spite.labels import INVALID, UNKNOWN, VALID


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#%02x%02x%02x" % rgb


def legend_html(counts: dict[int, int] | None = None) -> str:
    """Colour legend of the edge labels (with edge counts when given) and of the best path, in the colours the
    lines really render as."""
    rows = []
    for label in (VALID, UNKNOWN, INVALID):
        n = "" if counts is None else f" &nbsp;<b>{counts.get(label, 0)}</b>"
        rows.append(f'<span style="color:{_hex(SHOWN_COLORS[label])};font-size:1.3em">&#9632;</span> '
                    f"{LABEL_NAMES[label]}{n}")
    rows.append(f'<span style="color:{_hex(BEST_PATH_SHOWN)};font-size:1.3em">&#9632;</span> best path of the selected object')
    return '<div style="font-size:0.85em;line-height:1.5;padding:0 0.5em">' + "<br>".join(rows) + "</div>"


def guarded(bench: Workbench) -> Callable[[Callable[[viser.GuiEvent], None]], Callable[[viser.GuiEvent], None]]:
    """Decorator: a callback's SlrsError becomes a notification to the tab that caused it."""
    def wrap(fn: Callable[[viser.GuiEvent], None]) -> Callable[[viser.GuiEvent], None]:
        @wraps(fn)
        def inner(event: viser.GuiEvent) -> None:
            try:
                fn(event)
            except SlrsError as e:
                bench.notify("Refused", str(e), event.client, color="red")
        return inner
    return wrap


TREE_STATUS_TEXT = {
    OPEN: "open (not expanded yet)", EXPANDED: "expanded", REACH_PRUNED: "reachability-pruned",
    MOTION_PRUNED: "motion-pruned (a motion failed)", CANDIDATE: "on a candidate plan",
    VALIDATED: "validated (motions checked)", PERTURBATION: "perturbation (object to a buffer)"}


def tree_legend_html() -> str:
    """Colour legend of the search tree's node statuses (the spheres beside the shelf; click one to preview it)."""
    rows = [f'<span style="color:{_hex(rgb)};font-size:1.3em">&#9632;</span> {TREE_STATUS_TEXT.get(status, status)}'
            for status, rgb in STATUS_COLORS.items()]
    head = "<b>Search tree</b> (beside the shelf; click a node to show its arrangement)"
    return ('<div style="font-size:0.85em;line-height:1.5;padding:0 0.5em">' + head + "<br>"
            + "<br>".join(rows) + "</div>")


def stats_markdown(s: Stats | None) -> str:
    """The paper's Table I counters (and a few more) as a markdown table."""
    if s is None:
        return "_no run yet: Step, Next candidate or Run_"
    rows = [("solved", "yes" if s.solved else ("no: " + s.reason if s.reason else "not yet")),
            ("reachability prunes", s.reachability_prunes), ("motion prunes", s.motion_prunes),
            ("perturbations", s.perturbations), ("candidate plans", s.candidates),
            ("motion validations (edge checks)", s.motion_validations), ("roadmap queries", s.roadmap_queries),
            ("expansions", s.expansions), ("tree nodes", s.nodes), ("plan length", s.plan_length),
            ("motion time (s)", f"{s.motion_s:.2f}"), ("total time (s)", f"{s.total_s:.2f}")]
    return "| metric | value |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)


class Panel:
    """Builds the GUI and binds it to a Workbench, its solver session and its plan replay."""

    def __init__(self, bench: Workbench) -> None:
        self.bench = bench
        self.control = SolverControl(bench)
        self.replay = Replay(bench)
        gui = bench.server.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        self.guard = guarded(bench)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Scene", icon=viser.Icon.BOX):
            self._scene_tab(gui)
        with tabs.add_tab("Roadmap", icon=viser.Icon.ROUTE):
            self._roadmap_tab(gui)
        with tabs.add_tab("Solver", icon=viser.Icon.BINARY_TREE):
            self._solver_tab(gui)
        with tabs.add_tab("Replay", icon=viser.Icon.PLAYER_PLAY):
            self._replay_tab(gui)
        bench.listeners.append(self._on_change)
        bench.edit_listeners.append(self._on_edit)
        self.control.listeners.append(self._on_solver)
        self.replay.on_frame.append(self._on_frame)
        self._on_change()
        self._on_solver()

    # -- Scene tab ---------------------------------------------------------------------------
    def _scene_tab(self, gui: viser.GuiApi) -> None:
        b = self.bench
        self.summary = gui.add_markdown("")
        self.object = gui.add_dropdown("Object", tuple(b.layout.names) or ("(none)",),
                                       initial_value=b.selected or "(none)")
        self.free = gui.add_checkbox("Free placement", False, hint="Drop objects anywhere instead of snapping to the grid")
        self.goal_mode = gui.add_checkbox("Click sets goal", False,
                                          hint="Clicking a placement marker makes it the selected object's goal")
        self.detailed = gui.add_checkbox("Detailed robot", False,
                                         hint="The URDF's visual meshes (slow without a GPU) instead of its collision meshes")
        with gui.add_folder("Objects"):
            self.add_obj = gui.add_button("Add object", icon=viser.Icon.PLUS)
            self.remove_obj = gui.add_button("Remove selected", icon=viser.Icon.TRASH, color="red")
            self.clear_goal = gui.add_button("Clear selected goal")
        with gui.add_folder("Random problem"):
            self.problem_seed = gui.add_number("Seed", 0, step=1)
            self.problem_objects = gui.add_number("Objects", max(len(b.layout.names), 1), min=1, max=12, step=1)
            self.random = gui.add_button("Draw random problem", icon=viser.Icon.DICE)
        with gui.add_folder("File"):
            # No path fields: files come from the user's machine (upload) and go back to it (download), so
            # no page can make the server read or write a path of its choosing.
            self.bundled = gui.add_dropdown("Bundled scene", bundled_scene_names(),
                                            initial_value=initial_bundled(b.ws.scene.name))
            self.load = gui.add_button("Load bundled", icon=viser.Icon.FOLDER_OPEN)
            self.upload = gui.add_upload_button("Upload scene (.toml)", icon=viser.Icon.UPLOAD, mime_type=".toml",
                                                hint="Load a scene file from this computer")
            self.save = gui.add_button("Save (download)", icon=viser.Icon.DEVICE_FLOPPY,
                                       hint="Download the edited scene as a .toml file")
        g = self.guard

        @self.object.on_update
        def _(_: viser.GuiEvent) -> None:
            if self.object.value in b.layout.names:
                b.select(self.object.value)

        @self.free.on_update
        def _(_: viser.GuiEvent) -> None:
            b.free_placement = self.free.value

        @self.add_obj.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            b.add_object()

        @self.remove_obj.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            if b.selected is not None:
                b.remove_object(b.selected)

        @self.clear_goal.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            if b.selected is not None:
                b.set_goal(b.selected, None)

        @self.detailed.on_update
        def _(_: viser.GuiEvent) -> None:
            b.scene_view.set_detailed_robot(self.detailed.value)

        @self.goal_mode.on_update
        def _(_: viser.GuiEvent) -> None:
            b.click_sets_goal = self.goal_mode.value

        @self.random.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            b.random_problem(int(self.problem_seed.value), int(self.problem_objects.value))

        @self.load.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            b.load(bundled_scene(self.bundled.value), event.client)

        @self.upload.on_upload
        @g
        def _(event: viser.GuiEvent) -> None:
            f = event.target.value
            b.load(scene_from_bytes(f.content, f.name), event.client)

        @self.save.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            name, content = b.scene_file()
            b.notify("Saved", f"{name} sent to your browser's downloads", event.client)
            if event.client is not None:
                event.client.send_file_download(name, content)

    # -- Roadmap tab -------------------------------------------------------------------------
    def _roadmap_tab(self, gui: viser.GuiApi) -> None:
        b = self.bench
        self.legend = gui.add_html(legend_html())
        self.toggles = {label: gui.add_checkbox(f"Show {LABEL_NAMES[label]}", b.roadmap_view.shown[label]) for label in (VALID, UNKNOWN, INVALID)}
        for label, box in self.toggles.items():
            box.on_update(lambda _, label=label, box=box: b.roadmap_view.set_shown(label, box.value))
        self.show_best = gui.add_checkbox("Show best path", True)

        @self.show_best.on_update
        def _(_: viser.GuiEvent) -> None:
            b.roadmap_view.set_best_shown(self.show_best.value)
        self.roadmap_info = gui.add_markdown("")

    # -- Solver tab --------------------------------------------------------------------------
    def _solver_tab(self, gui: viser.GuiApi) -> None:
        c, g = self.control, self.guard
        self.algorithm = gui.add_dropdown("Algorithm", ("slrs", "lrs"), initial_value=c.algorithm)
        self.solver_seed = gui.add_number("Solver seed", c.seed, step=1)
        self.budget = gui.add_number("Budget (s)", c.budget_s, min=1.0, step=1.0)
        self.step_btn = gui.add_button("Step", icon=viser.Icon.PLAYER_TRACK_NEXT, hint="one solver event")
        self.next_btn = gui.add_button("Next candidate plan", icon=viser.Icon.PLAYER_SKIP_FORWARD)
        self.run_btn = gui.add_button("Run to end", icon=viser.Icon.PLAYER_PLAY)
        self.reset_btn = gui.add_button("Reset", icon=viser.Icon.REFRESH, color="gray")
        self.tree_legend = gui.add_html(tree_legend_html())
        self.stats_md = gui.add_markdown(stats_markdown(None))
        with gui.add_folder("Event log", expand_by_default=False):
            self.log_md = gui.add_markdown("")
        with gui.add_folder("LRS vs sLRS", expand_by_default=False) as self.compare_folder:
            self.compare_btn = gui.add_button("Compare on this problem", icon=viser.Icon.CHART_BAR)
        # Added with the first result: a plot element makes every page load plotly.js, slowing it by seconds.
        self.compare_plot: viser.GuiPlotlyHandle | None = None

        def settings() -> None:
            c.algorithm = self.algorithm.value
            c.seed = int(self.solver_seed.value)
            c.budget_s = float(self.budget.value)

        for h in (self.algorithm, self.solver_seed, self.budget):
            h.on_update(lambda _: (c.reset(), settings()))

        def advance(action: Callable[[], object]) -> Callable[[viser.GuiEvent], None]:
            def run(event: viser.GuiEvent) -> None:
                settings()
                action()
            return g(run)

        self.step_btn.on_click(advance(c.step))
        self.next_btn.on_click(advance(c.next_candidate))
        self.run_btn.on_click(advance(c.run_in_background))

        @self.reset_btn.on_click
        def _(_: viser.GuiEvent) -> None:
            c.reset()

        @self.compare_btn.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            problem = self.bench.solver_problem()
            self.compare_btn.disabled = True
            note = self._progress_note(event.client, "Comparing LRS and sLRS", problem.describe())

            def work() -> None:
                try:
                    results = compare(self.bench.ws, problem, float(self.budget.value), int(self.solver_seed.value))
                    if self.compare_plot is None:
                        with self.compare_folder:
                            self.compare_plot = gui.add_plotly(compare_figure(results), aspect=1.2)
                    else:
                        self.compare_plot.figure = compare_figure(results)
                finally:
                    self.compare_btn.disabled = False
                    if note is not None:
                        note.remove()

            threading.Thread(target=work, name="slrs-compare", daemon=True).start()

    def _progress_note(self, client: viser.ClientHandle | None, title: str, body: str) -> viser.NotificationHandle | None:
        return None if client is None else client.add_notification(title, body, loading=True, with_close_button=False)

    # -- Replay tab --------------------------------------------------------------------------
    def _replay_tab(self, gui: viser.GuiApi) -> None:
        r, g = self.replay, self.guard
        self.replay_info = gui.add_markdown("_solve a problem first (Solver tab)_")
        self.play_btn = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, disabled=True)
        self.pause_btn = gui.add_button("Pause", icon=viser.Icon.PLAYER_PAUSE, disabled=True)
        self.scrub = gui.add_slider("Frame", 0, 1, 1, 0, disabled=True)
        self.speed = gui.add_slider("Frames per second", 5, 120, 5, 30)
        with gui.add_folder("Export"):
            self.export_btn = gui.add_button("Export plan", icon=viser.Icon.DOWNLOAD, disabled=True)
        self._scrubbing_from_replay = False

        @self.play_btn.on_click
        def _(_: viser.GuiEvent) -> None:
            r.fps = float(self.speed.value)
            r.play()

        @self.pause_btn.on_click
        def _(_: viser.GuiEvent) -> None:
            r.pause()

        @self.speed.on_update
        def _(_: viser.GuiEvent) -> None:
            r.fps = float(self.speed.value)

        @self.scrub.on_update
        def _(_: viser.GuiEvent) -> None:
            if not self._scrubbing_from_replay:
                r.pause()
                r.show(int(self.scrub.value))

        @self.export_btn.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            res = self.control.result
            if not isinstance(res, Solved):
                raise SlrsError("no solved plan to export")
            name, content = plan_download(self.bench.ws, res.plan, res.stats)
            self.bench.notify("Plan exported", f"{name} sent to your browser's downloads", event.client)
            if event.client is not None:
                event.client.send_file_download(name, content)

    def _on_frame(self, k: int) -> None:
        self._scrubbing_from_replay = True
        try:
            self.scrub.value = k
        finally:
            self._scrubbing_from_replay = False

    # -- refresh -----------------------------------------------------------------------------
    def _on_edit(self) -> None:
        """The problem changed: the search and any plan belong to the old one."""
        self.replay.load(None)
        self.control.reset()
        rv = self.bench.roadmap_view  # a loaded scene brings a new view: keep the panel's toggles
        for label, box in self.toggles.items():
            if rv.shown[label] != box.value:
                rv.set_shown(label, box.value)

    def _on_solver(self) -> None:
        c = self.control
        self.stats_md.content = stats_markdown(c.stats())
        self.log_md.content = "\n".join(f"- {line}" for line in c.log[-15:][::-1]) or "_empty_"
        busy = c.running
        for h in (self.step_btn, self.next_btn, self.run_btn):
            h.disabled = busy or c.finished
        solved = isinstance(c.result, Solved)
        if solved and self.replay.plan is not c.result.plan:
            self.replay.load(c.result.plan)
            n = len(self.replay.timeline)
            self.scrub.max = max(n - 1, 1)
            self.replay_info.content = (f"plan: {len(c.result.plan.actions)} actions, {n} frames  \n"
                                        f"{c.result.plan.problem.describe()}")
        elif not solved and self.replay.plan is not None:
            self.replay.load(None)
        if not solved:
            self.replay_info.content = "_solve a problem first (Solver tab)_"
        for h in (self.play_btn, self.pause_btn, self.scrub, self.export_btn):
            h.disabled = not solved


    def _on_change(self) -> None:
        """Keep read-outs in step with the workbench (called after every labels refresh)."""
        b = self.bench
        labels = b.roadmap_view.labels
        counts = {int(k): int(v) for k, v in zip(*np.unique(labels, return_counts=True))}
        self.legend.content = legend_html(counts)
        rm, rv = b.ws.roadmap, b.roadmap_view
        self.roadmap_info.content = (f"{len(rm.nodes)} nodes, {len(rm.edges)} edges, drawn as "
                                     f"{rv.segment_count} gripper-path segments")
        names = tuple(b.layout.names) or ("(none)",)
        if tuple(self.object.options) != names:
            self.object.options = names
        if b.selected is not None and self.object.value != b.selected:
            self.object.value = b.selected
        scene = b.ws.scene
        placed = ", ".join(f"{n}: {self._where(n)}" for n in b.layout.names)
        self.summary.content = f"**{scene.name}**: {len(scene.placements)} placements, {len(b.layout.names)} objects  \n{placed}"

    def _where(self, name: str) -> str:
        p = self.bench.layout
        pl = self.bench.ws.scene.placements
        now = "free" if p.placement_of.get(name) is None else pl[p.placement_of[name]].name
        goal = "-" if p.goals.get(name) is None else pl[p.goals[name]].name
        return f"{now} -> {goal}"
