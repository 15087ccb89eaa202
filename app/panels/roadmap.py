"""The Roadmap tab: the edge-label legend with counts, which labels to draw, and the best-path toggle."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import viser
from slrs_app.panels.common import legend_box, swatch
from slrs_app.views.roadmap import BEST_PATH_SHOWN, LABEL_NAMES, SHOWN_COLORS

from slrs import INVALID, UNKNOWN, VALID

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench


@dataclass
class RoadmapTab:
    legend: viser.GuiHtmlHandle
    toggles: dict[int, viser.GuiCheckboxHandle]  # by SPITE label
    show_best: viser.GuiCheckboxHandle
    roadmap_info: viser.GuiMarkdownHandle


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
    return lambda _: bench.roadmap_view.set_shown(label, box.value)


def build_roadmap_tab(gui: viser.GuiApi, bench: Workbench) -> RoadmapTab:
    """The Roadmap tab's legend and toggles, bound to the workbench's roadmap view (whichever is current)."""
    legend = gui.add_html(legend_html())
    toggles = {label: gui.add_checkbox(f"Show {LABEL_NAMES[label]}", bench.roadmap_view.shown[label])
               for label in (VALID, UNKNOWN, INVALID)}
    for label, box in toggles.items():
        box.on_update(_toggle(bench, label, box))
    show_best = gui.add_checkbox("Show best path", True)

    @show_best.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.roadmap_view.set_best_shown(show_best.value)

    roadmap_info = gui.add_markdown("")
    return RoadmapTab(legend, toggles, show_best, roadmap_info)


def refresh_roadmap_tab(tab: RoadmapTab, bench: Workbench) -> None:
    """Edge counts per label and the roadmap's size."""
    rv, rm = bench.roadmap_view, bench.editor.ws.roadmap
    counts = {int(k): int(v) for k, v in zip(*np.unique(rv.labels, return_counts=True))}
    tab.legend.content = legend_html(counts)
    tab.roadmap_info.content = (f"{len(rm.nodes)} nodes, {len(rm.edges)} edges, drawn as "
                                f"{rv.segment_count} gripper-path segments")


def apply_toggles(tab: RoadmapTab, bench: Workbench) -> None:
    """A loaded scene brings a new roadmap view: it draws what the tab's toggles say."""
    rv = bench.roadmap_view
    for label, box in tab.toggles.items():
        if rv.shown[label] != box.value:
            rv.set_shown(label, box.value)
    if rv.best_shown != tab.show_best.value:
        rv.set_best_shown(tab.show_best.value)
