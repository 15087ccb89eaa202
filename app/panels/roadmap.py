"""The Roadmap tab: the edge-label legend with counts, which labels to draw, and the best-path toggle."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import viser
from slrs_app.panels.common import legend_box, swatch
from slrs_app.views.roadmap import BEST_PATH_SHOWN, LABEL_NAMES, MAX_DRAWN_SEGMENTS, SHOWN_COLORS

from slrs import INVALID, UNKNOWN, VALID

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench


@dataclass
class RoadmapTab:
    legend: viser.GuiHtmlHandle
    toggles: dict[int, viser.GuiCheckboxHandle]  # by SPITE label
    show_best: viser.GuiCheckboxHandle
    roadmap_info: viser.GuiMarkdownHandle
    lod_md: viser.GuiMarkdownHandle | None = None  # how many edges the level of detail draws (empty: all)
    max_drawn: viser.GuiNumberHandle | None = None  # the level of detail's segment budget
    pick: viser.GuiCheckboxHandle | None = None  # click an edge to inspect its swept volume
    carrying: viser.GuiCheckboxHandle | None = None
    only_blocked: viser.GuiCheckboxHandle | None = None
    best_btn: viser.GuiButtonHandle | None = None
    clear_btn: viser.GuiButtonHandle | None = None
    sweep_md: viser.GuiMarkdownHandle | None = None
    all_edges: viser.GuiCheckboxHandle | None = None  # every edge, not only what the step is about


def legend_html(counts: dict[int, int] | None = None) -> str:
    """Colour legend of the edge labels (with edge counts when given) and of the best path, in the colours the
    lines really render as."""
    rows = []
    for label in (VALID, UNKNOWN, INVALID):
        n = "" if counts is None else f" &nbsp;<b>{counts.get(label, 0)}</b>"
        rows.append(f"{swatch(SHOWN_COLORS[label])} {LABEL_NAMES[label]}{n}")
    rows.append(f"{swatch(BEST_PATH_SHOWN)} best path of the selected object")
    return legend_box(rows)


def _toggle(bench: Workbench, label: int, box: viser.GuiCheckboxHandle) -> Callable[[viser.GuiEvent], None]:
    """The callback of label `label`'s checkbox: draw those edges or not (in whichever roadmap view is current)."""
    def toggled(_: viser.GuiEvent) -> None:
        bench.roadmap_view.set_shown(label, box.value)
        refresh_lod_note(bench.roadmap_tab, bench)
    return toggled


def build_roadmap_tab(gui: viser.GuiApi, bench: Workbench) -> RoadmapTab:
    """The Roadmap tab's legend and toggles, bound to the workbench's roadmap view (whichever is current)."""
    legend = gui.add_html(legend_html())
    lod_md = gui.add_markdown("")
    toggles = {label: gui.add_checkbox(f"Show {LABEL_NAMES[label]}", bench.roadmap_view.shown[label])
               for label in (VALID, UNKNOWN, INVALID)}
    for label, box in toggles.items():
        box.on_update(_toggle(bench, label, box))
    all_edges = gui.add_checkbox("All edges", bench.roadmap_view.all_edges,
                                 hint="draw every edge of the shown labels; off: only what the step is about (the "
                                      "best or weighed path's edges and the edges the last move relabelled)")

    @all_edges.on_update
    def _(_: viser.GuiEvent) -> None:
        with bench.editor.lock:
            bench.roadmap_view.set_all_edges(bool(all_edges.value))
        refresh_lod_note(bench.roadmap_tab, bench)

    show_best = gui.add_checkbox("Show best path", True)

    @show_best.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.roadmap_view.set_best_shown(show_best.value)

    roadmap_info = gui.add_markdown("")
    max_drawn = gui.add_number("Segments drawn at most", MAX_DRAWN_SEGMENTS, min=1000, step=1000,
                               hint="level of detail: more shows more edges of a dense roadmap, fewer keeps a page "
                                    "without a GPU fluid (the most relevant edges are drawn first)")
    tab = RoadmapTab(legend, toggles, show_best, roadmap_info, lod_md=lod_md, max_drawn=max_drawn,
                     all_edges=all_edges)

    @max_drawn.on_update
    def _(_: viser.GuiEvent) -> None:
        v = max_drawn.value
        if not np.isfinite(v) or v < 1:
            return
        bench.set_max_drawn(int(v))

    with gui.add_folder("SPITE: why is an edge unknown?"):
        tab.pick = gui.add_checkbox("Click an edge to inspect it", False,
                                    hint="click near a drawn edge: its swept boxes are drawn and its blocker named")
        tab.carrying = gui.add_checkbox("As if carrying an object", False,
                                        hint="count the held object's part (purple boxes) too")
        tab.best_btn = gui.add_button("Inspect the best path", icon=viser.Icon.ROUTE)
        tab.only_blocked = gui.add_checkbox("Only edges the selected object blocks", False)
        tab.clear_btn = gui.add_button("Clear the swept boxes", icon=viser.Icon.ERASER, color="gray")
        tab.sweep_md = gui.add_markdown(SWEEP_HELP)

    @tab.pick.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.set_edge_picking(bool(tab.pick.value if tab.pick else False))

    @tab.carrying.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.reinspect()

    @tab.best_btn.on_click
    def _(event: viser.GuiEvent) -> None:
        bench.inspect_best_path(event.client)

    @tab.only_blocked.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.update_only_blocked()

    @tab.clear_btn.on_click
    def _(_: viser.GuiEvent) -> None:
        bench.clear_inspection()

    return tab


SWEEP_HELP = ("_tick 'Click an edge', then click a drawn edge (or inspect the best path): its swept boxes show, "
              "red where an object meets them_")


def sweep_markdown(lines: list[str]) -> str:
    """What the inspected edges' swept volumes say: one line per edge (the first few), or the help."""
    if not lines:
        return SWEEP_HELP
    more = f"\n- ... and {len(lines) - 8} more edges" if len(lines) > 8 else ""
    return "\n".join(f"- {x}" for x in lines[:8]) + more


def refresh_roadmap_tab(tab: RoadmapTab, bench: Workbench) -> None:
    """Edge counts per label and the roadmap's size."""
    rv, rm = bench.roadmap_view, bench.editor.ws.roadmap
    counts = {int(k): int(v) for k, v in zip(*np.unique(rv.labels, return_counts=True))}
    tab.legend.content = legend_html(counts)
    tab.roadmap_info.content = (f"{len(rm.nodes)} nodes, {len(rm.edges)} edges, drawn as "
                                f"{rv.segment_count} gripper-path segments")


def refresh_lod_note(tab: RoadmapTab, bench: Workbench) -> None:
    """The level of detail's note under the legend: how many edges are drawn of how many (empty when all are)."""
    note = bench.roadmap_view.lod_note()
    text = f"_{note}_" if note else ""
    if tab.lod_md is not None and tab.lod_md.content != text:
        tab.lod_md.content = text


def apply_toggles(tab: RoadmapTab, bench: Workbench) -> None:
    """A loaded scene brings a new roadmap view: it draws what the tab's toggles say."""
    rv = bench.roadmap_view
    if tab.max_drawn is not None and rv.max_drawn != int(tab.max_drawn.value):
        bench.set_max_drawn(int(tab.max_drawn.value))
    for label, box in tab.toggles.items():
        if rv.shown[label] != box.value:
            rv.set_shown(label, box.value)
    if rv.best_shown != tab.show_best.value:
        rv.set_best_shown(tab.show_best.value)
    if tab.all_edges is not None and rv.all_edges != bool(tab.all_edges.value):
        rv.set_all_edges(bool(tab.all_edges.value))
