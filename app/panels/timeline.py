"""The search timeline in the Solver tab: a step slider, back / forward / newest, the sentence explaining the
step shown (and the few before it, fading), jumps to the steps that matter (with keys, and a list of only those),
the clicked node's details and the tree's level of detail."""

from __future__ import annotations

import html
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import viser
from slrs_app.model.timeline import LANDMARKS, Landmark, SearchTimeline, Step
from slrs_app.model.tree_layout import node_text
from slrs_app.panels.common import run_on_every_page

from slrs import TreeNode

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench

NO_STEPS = "_no steps yet: Step, Next candidate or Run_"
RECENT_SHOWN = 4
KIND_COLORS = {"expand": "#3c78dc", "reachability prune": "#eb8c1e", "weigh": "#555555", "candidate plan": "#a050d2",
               "motion validated": "#28aa46", "motion prune": "#d72323", "perturbation": "#14afaf",
               "solved": "#28aa46", "failed": "#d72323"}
# Per landmark: the word on its jump buttons and its key (the key jumps forward, Shift + key back).
JUMPS: dict[Landmark, tuple[str, str]] = {Landmark.CANDIDATE: ("candidate", "c"), Landmark.FAILED: ("failed", "f"),
                                          Landmark.SPITE_PRUNE: ("SPITE prune", "x"),
                                          Landmark.PERTURB: ("perturbation", "p"), Landmark.SOLUTION: ("solution", "s")}
LANDMARK_COLORS = {Landmark.CANDIDATE: "#a050d2", Landmark.FAILED: "#d72323", Landmark.SPITE_PRUNE: "#c000c0",
                   Landmark.PERTURB: "#14afaf", Landmark.SOLUTION: "#28aa46"}
LISTED_AT_MOST = 40  # landmark rows in the filtered list (those nearest the step shown)


def jump_labels(kind: Landmark) -> tuple[str, str]:
    """The texts of a landmark's two jump buttons (unique on the page: the keys find the buttons by them)."""
    word = JUMPS[kind][0]
    return f"\u25c0 {word}", f"{word} \u25b6"


def keys_script() -> str:
    """Page script: each landmark's key clicks its forward jump button, Shift + key its back button, and the
    arrow keys click back / forward, as a click by hand would (so the server decides, as for any click).
    Keys typed into a text field are left alone; installed once per page."""
    table = {key: list(jump_labels(kind)) for kind, (_, key) in JUMPS.items()}  # key -> [back, forward]
    table["arrowright"] = ["forward \u25b6"] * 2
    table["arrowleft"] = ["\u25c0 back"] * 2
    return ("if (!window.__slrsKeys) { window.__slrsKeys = true; const T = " + json.dumps(table) + ";"
            "document.addEventListener('keydown', (e) => {"
            " const t = e.target;"
            " if (t && (t.isContentEditable || ['INPUT', 'TEXTAREA', 'SELECT'].includes(t.tagName))) return;"
            " if (t && t.closest && t.closest('[role=slider]')) return;"
            " if (e.ctrlKey || e.metaKey || e.altKey) return;"
            " const row = T[e.key.toLowerCase()]; if (!row) return;"
            " const want = row[e.shiftKey ? 0 : 1];"
            " const b = [...document.querySelectorAll('button')].find((x) => x.textContent.trim() === want);"
            " if (b && !b.disabled) { b.click(); e.preventDefault(); } }); }")


def install_keys(server: viser.ViserServer) -> None:
    """Give every page that connects the timeline's keys."""
    run_on_every_page(server, keys_script())


def landmarks_html(timeline: SearchTimeline | None, k: int) -> str:
    """The filtered list: only the steps that matter (the step shown, if it is one, in bold), nearest first."""
    marks = [] if timeline is None else timeline.landmarks()
    if not marks:
        return '<div style="font-size:0.85em;padding:0 0.5em"><i>no candidate plan, failed validation, SPITE ' \
               'prune, perturbation or solution yet</i></div>'
    near = sorted(marks, key=lambda s: (abs(s.index - k), s.index))[:LISTED_AT_MOST]
    rows = []
    for s in sorted(near, key=lambda s: s.index):
        assert s.landmark is not None
        tag = f'<b style="color:{LANDMARK_COLORS[s.landmark]}">{html.escape(str(s.landmark))}</b>'
        text = f"{s.index + 1}. {tag}: {html.escape(s.sentence)}"
        here = "font-weight:bold;background:#fff3b0" if s.index == k else ""
        rows.append(f'<div style="margin-bottom:0.25em;{here}">{text}</div>')
    more = "" if len(near) == len(marks) else f"<div><i>{len(marks) - len(near)} more further away</i></div>"
    return ('<div style="font-size:0.85em;line-height:1.3;padding:0 0.5em;max-height:22em;overflow-y:auto">'
            + "".join(rows) + more + "</div>")


def jump_hint(timeline: SearchTimeline | None, k: int) -> str:
    """Where the step shown stands among each landmark kind: 'candidate 2 of 5', one line."""
    if timeline is None:
        return ""
    parts = []
    for kind in LANDMARKS:
        at, total = timeline.landmark_rank(k, kind)
        if total:
            parts.append(f"{JUMPS[kind][0]} {at} of {total}")
    keys = ", ".join(f"{key}" for _, key in JUMPS.values())
    return (" &middot; ".join(parts) or "none recorded yet") + \
        f'<br><span style="opacity:0.7">keys {keys} jump forward, Shift + key back; arrows step</span>'


@dataclass
class TimelineSection:
    scrub: viser.GuiSliderHandle
    nav: viser.GuiButtonGroupHandle
    explain_html: viser.GuiHtmlHandle
    node_md: viser.GuiMarkdownHandle
    collapse: viser.GuiCheckboxHandle
    subtree_btn: viser.GuiButtonHandle
    whole_btn: viser.GuiButtonHandle
    jumps: dict[Landmark, viser.GuiButtonGroupHandle] = field(default_factory=dict)
    jump_md: viser.GuiHtmlHandle | None = None
    only_marks: viser.GuiCheckboxHandle | None = None  # list only the steps that matter
    marks_html: viser.GuiHtmlHandle | None = None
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
    with gui.add_folder("Jump to what matters"):
        jumps = {kind: gui.add_button_group(str(kind)[:1].upper() + str(kind)[1:], jump_labels(kind))
                 for kind in LANDMARKS}
        jump_md = gui.add_html(jump_hint(None, -1))
        only_marks = gui.add_checkbox("List only these steps", False,
                                      hint="list only candidate plans, failed validations, SPITE prunes, "
                                           "perturbations and solutions")
        marks_html = gui.add_html("")
    node_md = gui.add_markdown(node_markdown(None, None))
    collapse = gui.add_checkbox("Collapse pruned leaves", False, hint="fold pruned leaves into a count on their parent")
    subtree_btn = gui.add_button("Show the clicked node's subtree", icon=viser.Icon.ZOOM_IN, disabled=True)
    whole_btn = gui.add_button("Show the whole tree", icon=viser.Icon.ZOOM_OUT, disabled=True, color="gray")
    sec = TimelineSection(scrub, nav, explain_html, node_md, collapse, subtree_btn, whole_btn, jumps, jump_md,
                          only_marks, marks_html)

    def bind_jump(kind: Landmark, group: viser.GuiButtonGroupHandle) -> None:
        @group.on_click
        def _(event: viser.GuiEvent) -> None:
            forward = not str(group.value).startswith("\u25c0")
            if s.jump(kind, forward) is None:
                bench.notify("Nothing to jump to", f"no {'later' if forward else 'earlier'} {kind} "
                             f"{'in this run' if s.finished or s.running else 'recorded'}", event.client)

    for kind, group in jumps.items():
        bind_jump(kind, group)
    install_keys(bench.server)

    @only_marks.on_update
    def _(_: viser.GuiEvent) -> None:
        refresh_landmarks(sec, s.timeline, s.current_step())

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
    refresh_landmarks(sec, timeline, k)


def refresh_landmarks(sec: TimelineSection, timeline: SearchTimeline | None, k: int) -> None:
    """The jump read-out and, when ticked, the list of only the steps that matter, at step k."""
    if sec.jump_md is not None:
        sec.jump_md.content = f'<div style="font-size:0.8em;padding:0 0.5em">{jump_hint(timeline, k)}</div>'
    if sec.marks_html is not None and sec.only_marks is not None:
        sec.marks_html.content = landmarks_html(timeline, k) if sec.only_marks.value else ""


def on_node_clicked(sec: TimelineSection, node: TreeNode, timeline: SearchTimeline | None) -> None:
    sec.node_md.content = node_markdown(node, timeline)
    sec.subtree_btn.disabled = False

