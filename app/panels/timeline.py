"""The search timeline in the Solver tab: a step slider, back / forward / newest, the sentence explaining the
step shown (and the few before it, fading), the clicked node's details and the tree's level of detail."""

from __future__ import annotations

import html
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import viser
from slrs_app.model.timeline import SearchTimeline, Step
from slrs_app.model.tree_layout import node_text

from slrs import TreeNode

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench

NO_STEPS = "_no steps yet: Step, Next candidate or Run_"
RECENT_SHOWN = 4
KIND_COLORS = {"expand": "#3c78dc", "reachability prune": "#eb8c1e", "weigh": "#555555", "candidate plan": "#a050d2",
               "motion validated": "#28aa46", "motion prune": "#d72323", "perturbation": "#14afaf",
               "solved": "#28aa46", "failed": "#d72323"}


@dataclass
class TimelineSection:
    scrub: viser.GuiSliderHandle
    nav: viser.GuiButtonGroupHandle
    explain_html: viser.GuiHtmlHandle
    node_md: viser.GuiMarkdownHandle
    collapse: viser.GuiCheckboxHandle
    subtree_btn: viser.GuiButtonHandle
    whole_btn: viser.GuiButtonHandle
    following: bool = False  # the slider is being moved by the run, not by the user


def explanation_html(steps: Sequence[Step], total: int) -> str:
    """The step shown (first, in full) and the ones before it, greyer the older they are."""
    if not steps:
        return f'<div style="font-size:0.85em;padding:0 0.5em">{NO_STEPS.strip("_")}</div>'
    rows = []
    for age, s in enumerate(steps):
        color = KIND_COLORS.get(str(s.kind), "#555555")
        tag = f'<b style="color:{color}">{html.escape(str(s.kind))}</b>'
        text = html.escape(s.sentence)
        if age == 0:
            rows.append(f'<div style="margin-bottom:0.4em">step {s.index + 1} of {total} &middot; {tag}<br>'
                        f'<span style="font-size:1.05em">{text}</span></div>')
        else:
            rows.append(f'<div style="opacity:{max(0.25, 0.75 - 0.2 * age):.2f}">{s.index + 1}. {tag}: {text}</div>')
    return '<div style="font-size:0.85em;line-height:1.35;padding:0 0.5em">' + "".join(rows) + "</div>"


def node_markdown(node: TreeNode | None, timeline: SearchTimeline | None) -> str:
    """A clicked node's details: its action, status, depth and weight, and what the steps about it said."""
    if node is None or timeline is None:
        return "_click a tree node for its details_"
    ctx = timeline.ctx
    lines = [f"**node #{node.id}**: {node_text(node, ctx.objects, ctx.placements)}  ",
             f"status **{node.status}**, depth {node.depth}, weight {node.weight:.3g}"
             + ("" if node.parent is None else f", parent #{node.parent}")]
    about = timeline.steps_about(node.id)
    lines += [f"- step {s.index + 1}: {s.sentence}" for s in about[-6:]]
    return "\n".join(lines)


def build_timeline_section(gui: viser.GuiApi, bench: Workbench) -> TimelineSection:
    """The timeline's controls (inside the Solver tab), bound to the workbench's solver session."""
    s = bench.session
    scrub = gui.add_slider("Step", 1, 2, 1, 1, disabled=True, hint="scrub through the search: every solver event")
    nav = gui.add_button_group("Timeline", ("\u25c0 back", "forward \u25b6", "newest"))
    explain_html = gui.add_html(explanation_html([], 0))
    node_md = gui.add_markdown(node_markdown(None, None))
    collapse = gui.add_checkbox("Collapse pruned leaves", False, hint="fold pruned leaves into a count on their parent")
    subtree_btn = gui.add_button("Show the clicked node's subtree", icon=viser.Icon.ZOOM_IN, disabled=True)
    whole_btn = gui.add_button("Show the whole tree", icon=viser.Icon.ZOOM_OUT, disabled=True, color="gray")
    sec = TimelineSection(scrub, nav, explain_html, node_md, collapse, subtree_btn, whole_btn)

    @scrub.on_update
    def _(_: viser.GuiEvent) -> None:
        if not sec.following:
            bench.show_step(int(scrub.value) - 1)

    @nav.on_click
    def _(event: viser.GuiEvent) -> None:
        v = str(nav.value)
        if v.startswith("\u25c0"):
            s.back()
        elif v.startswith("forward"):
            s.step()
        else:
            s.scrub(None)
            bench.show_step(None)

    @collapse.on_update
    def _(_: viser.GuiEvent) -> None:
        bench.tree_view.set_view(collapse_pruned=bool(collapse.value))

    @subtree_btn.on_click
    def _(_: viser.GuiEvent) -> None:
        if bench.clicked_node is not None:
            bench.tree_view.set_view(root=bench.clicked_node)
            whole_btn.disabled = False

    @whole_btn.on_click
    def _(_: viser.GuiEvent) -> None:
        bench.tree_view.set_view(root=None)
        whole_btn.disabled = True

    return sec


def follow_step(sec: TimelineSection, timeline: SearchTimeline | None, k: int) -> None:
    """Step k (0-based; -1: none) is shown: the slider, its range and the explanation follow."""
    n = 0 if timeline is None else len(timeline)
    sec.following = True
    try:
        sec.scrub.max = max(n, 2)
        sec.scrub.value = max(k + 1, 1)  # type: ignore[misc]  # (viser 1.1.1: mypy misses the setter)
        sec.scrub.disabled = n < 2
    finally:
        sec.following = False
    steps = [] if timeline is None or k < 0 else timeline.recent(k, RECENT_SHOWN)
    sec.explain_html.content = explanation_html(steps, n)


def on_node_clicked(sec: TimelineSection, node: TreeNode, timeline: SearchTimeline | None) -> None:
    sec.node_md.content = node_markdown(node, timeline)
    sec.subtree_btn.disabled = False

