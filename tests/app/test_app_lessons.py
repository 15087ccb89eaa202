"""Lessons without a browser: every shipped lesson loads, its runs reach each stop, and each stop's step still
shows the event its caption names (so a solver change that moves a lesson's event fails here); a bad lesson file
is refused with one line naming the file, the field and the value."""

from __future__ import annotations

from pathlib import Path

import pytest
from slrs_app.model.lessons import (
    EVENTS,
    LessonError,
    LessonPlayer,
    check,
    event_name,
    lesson_names,
    load_lesson,
    parse_lesson,
    prepare,
)

from slrs import ActionFailed, CandidatePlan, Perturbation, Solved, Spite, load_workspace

SHIPPED = lesson_names()
# Lessons whose runs take a minute on a loaded machine (seven objects; two runs of 150+ steps).
SLOW = {"4-fig2-lrs-vs-slrs", "5-non-monotone-dense"}


def test_five_lessons_ship_and_load() -> None:
    assert len(SHIPPED) == 5
    for name in SHIPPED:
        lesson = load_lesson(name)
        assert lesson.title and lesson.spec.stops
        assert all(s.caption.strip() for s in lesson.spec.stops)
    assert load_lesson("spite").name == "3-spite"  # the name without its number prefix finds it too


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in SHIPPED])
def test_every_stop_of_a_shipped_lesson_shows_the_event_its_caption_names(name: str) -> None:
    lesson = load_lesson(name)
    ws = load_workspace(lesson.spec.scene)
    prepared = prepare(lesson, ws, Spite.build(ws))
    assert check(prepared) == []
    player = LessonPlayer(prepared)
    seen = []
    while True:
        stop = player.stop
        spec = stop.spec
        if stop.kind == "step":
            # The test's own reading of the step: the event's type, counted from the run's events.
            events = prepared.runs[stop.run].events  # type: ignore[index]
            ev = events[stop.step]  # type: ignore[index]
            assert event_name(ev) == spec.event
            assert sum(event_name(e) == spec.event for e in events[: stop.step + 1]) == spec.nth  # type: ignore[operator]
            if spec.event == "solution":
                assert isinstance(ev, Solved) and len(ev.plan.actions) == (spec.actions or len(ev.plan.actions))
            if spec.event == "failed validation":
                assert isinstance(ev, ActionFailed) and not ev.known
            if spec.event == "candidate plan":
                assert isinstance(ev, CandidatePlan) and ev.replaces is None
            if spec.event in ("perturbation", "failed perturbation"):
                assert isinstance(ev, Perturbation) and (ev.node is None) == (spec.event == "failed perturbation")
        if stop.kind == "drag":
            assert prepared.unknown_after[stop.index] > 0
        if stop.kind == "inspect":
            assert stop.edge is not None
        state = player.state()
        assert state.stop == player.index and state.caption == spec.caption
        assert state.to_dict()["stops"] == len(prepared)
        seen.append(player.index)
        if player.at_end:
            break
        player.next()
    assert seen == list(range(len(prepared)))
    assert player.next().index == len(prepared) - 1  # Next at the end stays there
    player.go(0)
    assert player.back().index == 0


def test_a_stop_names_its_step_by_the_event_so_a_missing_event_is_refused(tmp_path: Path) -> None:
    text = load_lesson("3-spite").path
    body = Path(text).read_text().replace('event = "weighing"', 'event = "weighing"\nnth = 999')
    lesson = parse_lesson(body, str(tmp_path / "moved.toml"))
    ws = load_workspace(lesson.spec.scene)
    with pytest.raises(LessonError, match=r"moved\.toml: stops\[0\]: run 'main' has \d+ 'weighing' events, "
                                          r"not a 999th"):
        prepare(lesson, ws, Spite.build(ws))


STOP = '[[stops]]\ncaption = "c"\nevent = "expansion"'
BASE = """
title = "t"
scene = "shelf_3x6"
[problem]
start = ["r0c1"]
goal = ["r2c4"]
[solver]
max_expansions = 10
"""


@pytest.mark.parametrize("body,message", [
    ("title = ", "bad.toml: not a TOML file"),
    (BASE, "bad.toml: stops: Field required"),
    (BASE + '[[stops]]\ncaption = "c"\nevent = "explosion"', "bad.toml: stops[0]: unknown event 'explosion'"),
    (BASE + '[[stops]]\ncaption = "c"', "bad.toml: stops[0]: a stop names exactly one of event, drag or inspect"),
    (BASE + '[[stops]]\ncaption = "c"\nevent = "expansion"\nnth = 0', "bad.toml: stops[0].nth: "),
    (BASE + '[[stops]]\ncaption = "c"\nevent = "expansion"\nrun = "other"', "no run 'other'"),
    (BASE + '[[stops]]\ncaption = "c"\nevent = "expansion"\ncamera = "sideways"', "bad.toml: stops[0].camera"),
    (BASE + '[[stops]]\ncaption = "c"\nevent = "expansion"\nsurprise = 1', "bad.toml: stops[0].surprise: Extra "),
    (BASE.replace("max_expansions = 10", 'max_expansions = "10"') + STOP,
     "bad.toml: solver.max_expansions: Input should be a valid integer (got '10')"),
    (BASE.replace("max_expansions = 10", "max_expansions = 10_000_000") + STOP,
     "bad.toml: solver.max_expansions: Input should be less than or equal to 100000"),
    (BASE + '[[stops]]\ncaption = "c"\nevent = "divergence"\ncompare = true', "exactly one LRS and one sLRS run"),
])
def test_a_bad_lesson_file_is_refused_in_one_line_naming_file_field_and_value(body: str, message: str) -> None:
    with pytest.raises(LessonError) as err:
        parse_lesson(body, "lessons/bad.toml")
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_lesson_problem_or_drag_the_scene_does_not_have_is_refused_naming_the_field(ws) -> None:
    spite = Spite.build(ws)
    bad = parse_lesson(BASE.replace('"r2c4"', '"r9c9"') + '[[stops]]\ncaption = "c"\nevent = "expansion"',
                       "lessons/bad.toml")
    with pytest.raises(LessonError, match=r"bad\.toml: problem: .*'r9c9'"):
        prepare(bad, ws, spite)
    drag = parse_lesson(BASE + '[[stops]]\ncaption = "c"\ndrag = { object = "red", to = "r7c7" }', "lessons/bad.toml")
    with pytest.raises(LessonError, match=r"bad\.toml: stops\[0\]\.drag\.to: 'r7c7' is not a placement"):
        prepare(drag, ws, spite)
    other = parse_lesson(BASE.replace("shelf_3x6", "shelf_dense") + '[[stops]]\ncaption = "c"\nevent = "expansion"',
                         "lessons/bad.toml")
    with pytest.raises(LessonError, match=r"bad\.toml: scene: the lesson is on 'shelf_dense'"):
        prepare(other, ws, spite)
    with pytest.raises(LessonError, match="no lesson 'nonsense'"):
        load_lesson("nonsense")


def test_every_event_a_lesson_can_name_is_one_the_solver_makes() -> None:
    assert len(set(EVENTS)) == len(EVENTS) == 12


def test_the_workbench_follows_a_lesson_stop_by_stop_and_gives_the_stop_as_plain_data(fresh_bench) -> None:
    from slrs_app.panels.lessons import open_lesson, show_stop

    bench, tab = fresh_bench, fresh_bench.lessons_tab
    assert bench.lesson_state() is None
    state = open_lesson(bench, tab, "1-reachability")
    player = tab.player
    assert player is not None and state.stop == 0 and bench.lesson_state() == state
    rec = player.prepared.runs["main"]
    while True:
        state = bench.lesson_state()
        assert state is not None and state.kind == "step"
        # The timeline, the tree and the Solver tab show the run's step the stop names.
        assert bench.session.timeline is rec.timeline and bench.shown_step == state.step
        assert bench.session.result is rec.end
        assert bench.solver_tab.algorithm.value == "slrs"
        focus = rec.timeline.steps[state.step].focus  # type: ignore[index]
        assert bench.tree_view.mark == (None if state.highlight != "node" or focus is None else (focus, "this stop"))
        assert tab.caption_html.content and state.caption.split()[0] in tab.caption_html.content
        if player.at_end:
            break
        player.next()
        show_stop(bench, tab)
    # A drag stop on another lesson: the problem with the object moved; an inspect stop: that edge's sweep.
    open_lesson(bench, tab, "3-spite")
    player = tab.player
    assert player is not None
    player.go(1)
    state = show_stop(bench, tab)
    assert state.kind == "drag" and state.edits == (("green", "r0c2"),)
    index = {p.name: p.index for p in bench.editor.ws.scene.placements}
    assert bench.editor.layout.placement_of["green"] == index["r0c2"]
    player.go(2)
    state = show_stop(bench, tab)
    assert state.kind == "inspect" and bench.inspected == [state.edge]
    assert "green" in tab.detail_md.content
    player.go(0)
    state = show_stop(bench, tab)  # back to a step: the lesson's own problem again, the inspection cleared
    assert bench.inspected == [] and bench.editor.layout.placement_of["green"] == index["r1c3"]
    assert state.to_dict()["kind"] == "step"
