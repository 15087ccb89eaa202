"""The workbench's control panel: scene editing, roadmap legend and toggles, solver, replay.

Every control is server-scoped, so all tabs share one panel state; callbacks
catch `SlrsError` and show it as a notification to the tab that clicked.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import wraps
from pathlib import Path

import numpy as np
import viser

from slrs.errors import SlrsError
from slrs.spite import INVALID, UNKNOWN, VALID

from slrs_app.roadmap_view import BEST_PATH_COLOR, LABEL_COLORS, LABEL_NAMES
from slrs_app.workbench import Workbench


def _hex(rgb: tuple[int, int, int]) -> str:
    return "#%02x%02x%02x" % rgb


def legend_html(counts: dict[int, int] | None = None) -> str:
    """Colour legend of the edge labels (with edge counts when given) and of the best path."""
    rows = []
    for label in (VALID, UNKNOWN, INVALID):
        n = "" if counts is None else f" &nbsp;<b>{counts.get(label, 0)}</b>"
        rows.append(f'<span style="color:{_hex(LABEL_COLORS[label])};font-size:1.3em">&#9632;</span> '
                    f"{LABEL_NAMES[label]}{n}")
    rows.append(f'<span style="color:{_hex(BEST_PATH_COLOR)};font-size:1.3em">&#9632;</span> best path of the selected object')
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


class Panel:
    """Builds the GUI and binds it to a Workbench."""

    def __init__(self, bench: Workbench) -> None:
        self.bench = bench
        gui = bench.server.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        self.guard = guarded(bench)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Scene", icon=viser.Icon.BOX):
            self._scene_tab(gui)
        with tabs.add_tab("Roadmap", icon=viser.Icon.ROUTE):
            self._roadmap_tab(gui)
        bench.listeners.append(self._on_change)
        self._on_change()

    # -- Scene tab ---------------------------------------------------------------------------
    def _scene_tab(self, gui: viser.GuiApi) -> None:
        b = self.bench
        self.summary = gui.add_markdown("")
        self.object = gui.add_dropdown("Object", tuple(b.layout.names) or ("(none)",),
                                       initial_value=b.selected or "(none)")
        self.free = gui.add_checkbox("Free placement", False, hint="Drop objects anywhere instead of snapping to the grid")
        self.goal_mode = gui.add_checkbox("Click sets goal", False,
                                          hint="Clicking a placement marker makes it the selected object's goal")
        with gui.add_folder("Objects"):
            self.add_obj = gui.add_button("Add object", icon=viser.Icon.PLUS)
            self.remove_obj = gui.add_button("Remove selected", icon=viser.Icon.TRASH, color="red")
            self.clear_goal = gui.add_button("Clear selected goal")
        with gui.add_folder("File"):
            self.path = gui.add_text("Scene file", str(b.ws.scene.path or b.ws.scene.name))
            self.load = gui.add_button("Load", icon=viser.Icon.FOLDER_OPEN)
            self.save = gui.add_button("Save", icon=viser.Icon.DEVICE_FLOPPY)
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

        @self.goal_mode.on_update
        def _(_: viser.GuiEvent) -> None:
            b.click_sets_goal = self.goal_mode.value

        @self.load.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            b.load(self.path.value, event.client)

        @self.save.on_click
        @g
        def _(event: viser.GuiEvent) -> None:
            path = b.save(Path(self.path.value))
            b.notify("Saved", f"scene written to {path}", event.client)
            if event.client is not None:
                event.client.send_file_download(path.name, path.read_bytes())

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

    # -- refresh -----------------------------------------------------------------------------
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
