"""The Lessons tab: the shipped lessons, Back / Next through a lesson's stops, and the stop's caption.

A stop puts the workbench where its lesson says: the lesson's problem (with the stop's drags) on the shelf, the
run's recorded step on the timeline and in the tree (the Solver tab follows), LRS and sLRS side by side for a
comparison, an edge's swept boxes for an inspection, then the stop's camera and highlight. The current stop is
`LessonsTab.state` (plain data, see slrs_app.model.lessons.StopState).
"""

from __future__ import annotations

import html
import threading
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import viser
from slrs_app.follow import LESSON
from slrs_app.model.lessons import (
    LessonPlayer,
    PreparedLesson,
    StopState,
    lesson_names,
    load_lesson,
    one_line,
    prepare,
    stop_heading,
)
from slrs_app.panels.compare import counters_markdown
from slrs_app.views.lesson import LessonView

from slrs import SlrsError, Spite, load_scene

if TYPE_CHECKING:
    from slrs_app.workbench import Workbench

BACK, NEXT = "\u25c0 Back", "Next \u25b6"
NO_LESSON = "_Choose a lesson and open it; Next and Back walk its stops._"
SCENE_DEFAULT = "scene default"  # the Solver tab's Reachability entry for the scene's own mode


@dataclass
class LessonsTab:
    choice: viser.GuiDropdownHandle
    open_btn: viser.GuiButtonHandle
    nav: viser.GuiButtonGroupHandle
    close_btn: viser.GuiButtonHandle
    heading_md: viser.GuiMarkdownHandle
    caption_html: viser.GuiHtmlHandle
    detail_md: viser.GuiMarkdownHandle
    view: LessonView | None = None
    player: LessonPlayer | None = None
    state: StopState | None = None  # the stop shown (None: no lesson open)
    prepared: dict[str, PreparedLesson] = field(default_factory=dict)  # by lesson name, on the current scene
    lock: threading.Lock = field(default_factory=threading.Lock)  # one lesson opens at a time


def titles() -> dict[str, str]:
    """Each shipped lesson's dropdown entry -> its name."""
    out: dict[str, str] = {}
    for name in lesson_names():
        out[f"{len(out) + 1}. {load_lesson(name).title}"] = name
    return out


def caption_html(state: StopState | None) -> str:
    """The stop's caption, large enough to read on a projector."""
    if state is None:
        return ""
    return (f'<div style="font-size:1.05em;line-height:1.45;padding:0 0.5em">'
            f"{html.escape(one_line(state.caption))}</div>")


def build_lessons_tab(gui: viser.GuiApi, bench: Workbench) -> LessonsTab:
    """The Lessons tab's controls, bound to the workbench."""
    entries = titles()
    choice = gui.add_dropdown("Lesson", tuple(entries), hint="a prepared walk through one problem, stop by stop")
    open_btn = gui.add_button("Open lesson", icon=viser.Icon.SCHOOL)
    nav = gui.add_button_group("Stops", (BACK, NEXT))
    close_btn = gui.add_button("Close lesson", icon=viser.Icon.X, color="gray", disabled=True)
    heading = gui.add_markdown(NO_LESSON)
    caption = gui.add_html("")
    detail = gui.add_markdown("")
    tab = LessonsTab(choice, open_btn, nav, close_btn, heading, caption, detail)

    @open_btn.on_click
    def _(event: viser.GuiEvent) -> None:
        name = entries[str(choice.value)]
        note = None if event.client is None else event.client.add_notification(
            "Opening the lesson", "recording its runs", loading=True, with_close_button=False)

        def work() -> None:
            try:
                open_lesson(bench, tab, name)
            except SlrsError as e:
                bench.notify("Lesson refused", str(e), event.client, color="red")
            finally:
                if note is not None:
                    note.remove()

        threading.Thread(target=work, name="slrs-lesson", daemon=True).start()

    @nav.on_click
    def _(event: viser.GuiEvent) -> None:
        with tab.lock:  # one stop at a time (a lesson being opened finishes first)
            if tab.player is None:
                return
            if str(nav.value) == BACK:
                tab.player.back()
            else:
                tab.player.next()
            try:
                show_stop(bench, tab)
            except SlrsError as e:
                bench.notify("Lesson refused", str(e), event.client, color="red")

    @close_btn.on_click
    def _(_: viser.GuiEvent) -> None:
        close_lesson(bench, tab)

    return tab


def open_lesson(bench: Workbench, tab: LessonsTab, name: str) -> StopState:
    """Load the lesson's scene if another is shown, record its runs (once per scene) and show its first stop."""
    with tab.lock:
        lesson = load_lesson(name)
        if bench.editor.ws.scene.name != lesson.spec.scene:
            bench.load(load_scene(lesson.spec.scene))
            tab.prepared.clear()
            tab.view = None
        ws = bench.editor.ws
        prep = tab.prepared.get(name)
        if prep is None or prep.ws is not ws:
            prep = tab.prepared[name] = prepare(lesson, ws, Spite.build(ws))
        if tab.view is None or tab.view.ws is not ws:
            tab.view = LessonView(bench.server, ws, captions=getattr(bench, "lesson_captions", False))
        tab.player = LessonPlayer(prep)
        tab.close_btn.disabled = False
        return show_stop(bench, tab)


def close_lesson(bench: Workbench, tab: LessonsTab) -> None:
    """Leave the lesson: its halo, marks and side-by-side view go; the problem and the run shown stay."""
    tab.player, tab.state = None, None
    if tab.view is not None:
        tab.view.halo(None)
        tab.view.set_caption("")
    if bench.tree_view.mark is not None:
        bench.tree_view.set_mark(None)
    if bench.side_by_side:
        bench.set_side_by_side(False)
    tab.close_btn.disabled = True
    tab.heading_md.content = NO_LESSON
    tab.caption_html.content = ""
    tab.detail_md.content = ""
    bench.followers.publish(LESSON, None)


def _shown_problem(bench: Workbench, prep: PreparedLesson, edits: tuple[tuple[str, int], ...]) -> None:
    """Put the lesson's problem, with `edits` (object, placement) applied to its start, in the editor (unless it
    is there already, so the run shown is kept)."""
    problem = prep.problem
    start = dict(zip(problem.names, problem.start))
    for obj, placement in edits:
        start[obj] = placement
    starts = [start[n] for n in problem.names]
    lay = bench.editor.layout
    same = (list(lay.names) == list(problem.names)
            and [lay.placement_of.get(n) for n in problem.names] == starts
            and [lay.goals.get(n) for n in problem.names] == list(problem.goal))
    if not same:
        bench.editor.set_problem(problem.names, starts, list(problem.goal), problem.shapes)


def _solver_settings(bench: Workbench, algorithm: str, strategy: str, reachability: str | None, seed: int) -> None:
    """The Solver tab shows the run's settings (each change resets the session, as a user's would)."""
    st = bench.solver_tab
    st.algorithm.value = algorithm  # type: ignore[misc]  # (viser 1.1.1: mypy misses the setters)
    if st.strategy is not None:
        st.strategy.value = strategy  # type: ignore[misc]
    if st.reachability is not None:
        st.reachability.value = reachability or SCENE_DEFAULT  # type: ignore[misc]
    st.solver_seed.value = seed  # type: ignore[misc]


def show_stop(bench: Workbench, tab: LessonsTab) -> StopState:
    """Show the player's current stop on the workbench; returns it as plain data (also `tab.state`)."""
    player, view = tab.player, tab.view
    if player is None or view is None:
        raise SlrsError("no lesson is open")
    prep, stop = player.prepared, player.stop
    state = player.state()
    view.halo(None)
    _shown_problem(bench, prep, stop.edits)
    detail = ""
    if stop.kind == "compare":
        if bench.paired is not prep.paired:
            bench.set_paired(prep.paired)
        if not bench.side_by_side:
            bench.set_side_by_side(True)
        k = stop.shared_step if stop.shared_step is not None else 0
        bench.show_compare(k)
        run = prep.paired
        if run is not None:
            lrs_step = run.step("lrs", k)
            node = run.timelines["lrs"].node_at(run.step_index("lrs", k), lrs_step.shown)
            if node is not None:
                bench.editor.preview(run.problem, node)
        detail = counters_markdown(prep.paired, k)
    else:
        if bench.side_by_side:
            bench.set_side_by_side(False)
    if stop.kind == "step" and stop.run is not None and stop.step is not None:
        rec = prep.runs[stop.run]
        if bench.session.solver is not rec.solver:
            c = rec.config
            _solver_settings(bench, c.algorithm, c.strategy, c.reachability, c.seed)
            bench.session.show_recorded(rec.solver, rec.events, rec.timeline)
        bench.show_step(stop.step)
        step = rec.timeline.steps[stop.step]
        detail = f"**{rec.config.algorithm.upper()}, {rec.config.strategy} strategy**, step {stop.step + 1} " \
                 f"of {len(rec.timeline)}: {step.sentence}"
    if stop.kind in ("drag", "inspect") and stop.object is not None:
        bench.editor.select(stop.object)
    if stop.kind == "drag":
        n = prep.unknown_after.get(stop.index, 0)
        detail = f"{n} roadmap edges SPITE called VALID before this drag are UNKNOWN after it."
    if stop.kind == "inspect" and stop.edge is not None:
        lines = bench.inspect_edges([stop.edge], picked=True)
        detail = " ".join(lines)
    elif bench.inspected:
        bench.clear_inspection()
    mark = None
    if state.highlight == "node" and stop.kind == "step" and stop.run is not None and stop.step is not None:
        focus = prep.runs[stop.run].timeline.steps[stop.step].focus
        mark = None if focus is None else (focus, "this stop")
    if bench.tree_view.mark != mark:
        bench.tree_view.set_mark(mark)
    if state.highlight == "object" or stop.kind in ("drag", "inspect"):
        view.halo(stop.object)
    view.point_camera(state.camera, bench.followers.audience())  # a detached viewer keeps its own camera
    bench.followers.publish(LESSON, state.to_dict())
    view.set_caption(f"{stop_heading(state)}: {one_line(state.caption)}")
    tab.state = state
    tab.heading_md.content = f"**{html.escape(state.title)}**, {stop_heading(state)}"
    tab.caption_html.content = caption_html(state)
    tab.detail_md.content = detail
    return state
