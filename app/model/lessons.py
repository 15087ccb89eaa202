"""Lessons: a prepared walk through one problem, stop by stop, each stop with a caption in plain words.

A lesson is a TOML file in the `lessons/` folder shipped with the workbench (see docs/lessons.md): a scene, a
problem, the solver's settings (bounded by `max_expansions`, so every run of a lesson makes the same steps on any
machine) and an ordered list of stops. A stop shows a timeline step, named by the event it shows ("the 1st failed
validation" of a run), or an edit (an object dragged to a placement, one edge it makes UNKNOWN inspected), or the
LRS and sLRS runs side by side. Naming the event rather than a step index keeps a stop on what its caption speaks
of when the solver changes, and lets a test check that it still does (`check`).

The file format and its checks are in slrs_app.model.lesson_file. `prepare` runs a lesson's solver runs (each
from a fresh SPITE, so nothing an earlier run did changes them) and resolves every stop to what it shows;
`LessonPlayer` walks the stops and gives the current one as plain data.
No viser here.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from slrs_app.model.compare import PairedRun, first_divergence, first_weight_difference
from slrs_app.model.lesson_file import (
    COMPARE_EVENTS,
    EVENTS,
    Lesson,
    LessonError,
    RunConfig,
    StopSpec,
    event_name,
    lesson_names,
    load_lesson,
    ordinal,
    parse_lesson,
)
from slrs_app.model.timeline import ExplainContext, SearchTimeline, Step

from slrs import (
    ALGORITHMS,
    UNKNOWN,
    VALID,
    ActionFailed,
    CandidatePlan,
    Event,
    Failed,
    Perturbation,
    Problem,
    SlrsError,
    Solved,
    Solver,
    Spite,
    Workspace,
    problem_from_names,
)
from slrs.drawing import blocked_edges, edge_sweep

__all__ = ["EVENTS", "LessonError", "LessonPlayer", "PreparedLesson", "StopState", "check", "event_name",
           "lesson_names", "load_lesson", "one_line", "parse_lesson", "prepare", "stop_heading"]


# -- preparing: the runs recorded, every stop resolved ---------------------------------------------------------
@dataclass
class RecordedRun:
    """One of a lesson's runs, recorded to its end."""

    config: RunConfig
    solver: Solver
    events: list[Event]
    timeline: SearchTimeline

    @property
    def end(self) -> Solved | Failed:
        last = self.events[-1]
        assert isinstance(last, Solved | Failed)
        return last

    def nth(self, event: str, n: int) -> int | None:
        """The step index of the n-th (1-based) event of this name; None if the run has fewer."""
        seen = 0
        for i, ev in enumerate(self.events):
            if event_name(ev) == event:
                seen += 1
                if seen == n:
                    return i
        return None


@dataclass(frozen=True)
class Stop:
    """A stop resolved to what it shows."""

    index: int
    spec: StopSpec
    kind: Literal["step", "drag", "inspect", "compare"]
    run: str | None  # the run whose step it shows (step and compare stops)
    step: int | None  # that run's step index (step stops, and compare stops on a run's event)
    shared_step: int | None  # compare stops: the step both trees show
    edits: tuple[tuple[str, int], ...]  # (object, placement) drags in force at this stop, in order
    edge: int | None  # inspect stops: the edge shown
    object: str | None  # the object the stop is about (the step's moved object, the dragged or inspected one)

    @property
    def caption(self) -> str:
        return self.spec.caption


@dataclass
class PreparedLesson:
    """A lesson with its runs recorded and its stops resolved, on workspace `ws`."""

    lesson: Lesson
    ws: Workspace
    problem: Problem
    runs: dict[str, RecordedRun]
    stops: list[Stop]
    paired: PairedRun | None
    unknown_after: dict[int, int] = field(default_factory=dict)  # drag stop -> edges VALID before, UNKNOWN after

    def __len__(self) -> int:
        return len(self.stops)


def lesson_problem(lesson: Lesson, ws: Workspace) -> Problem:
    """The lesson's problem on `ws` (a bad placement or object name is refused naming the lesson file)."""
    p = lesson.spec.problem
    try:
        return problem_from_names(ws, list(p.start), list(p.goal), None if p.objects is None else list(p.objects))
    except SlrsError as e:
        raise LessonError(f"{lesson.path}: problem: {e}") from None


def record_run(ws: Workspace, problem: Problem, config: RunConfig, spite: Spite) -> RecordedRun:
    """Run one of a lesson's runs to its end from a fresh SPITE, bounded by its expansions only."""
    solver = Solver(ws, problem, config.algorithm, math.inf, config.seed, spite=spite.fresh(),
                    strategy=config.strategy, reachability=config.reachability, max_expansions=config.max_expansions)
    timeline = SearchTimeline(ExplainContext.of(problem, config.algorithm, config.strategy))
    events: list[Event] = []
    for ev in solver.events():
        events.append(ev)
        timeline.append(ev)
    return RecordedRun(config, solver, events, timeline)


def _placement(lesson: Lesson, ws: Workspace, name: str, where: str) -> int:
    by_name = {p.name: p.index for p in ws.scene.placements}
    if name not in by_name:
        raise LessonError(f"{lesson.path}: {where}: {name!r} is not a placement of scene {ws.scene.name!r}")
    return by_name[name]


def _object(lesson: Lesson, problem: Problem, name: str, where: str) -> str:
    if name not in problem.names:
        raise LessonError(f"{lesson.path}: {where}: no object {name!r} (objects: {', '.join(problem.names)})")
    return name


def _arrangement(problem: Problem, edits: Sequence[tuple[str, int]]) -> dict[str, int]:
    at = dict(zip(problem.names, problem.start))
    for obj, placement in edits:
        at[obj] = placement
    return at


def _place(spite: Spite, ws: Workspace, problem: Problem, at: dict[str, int]) -> None:
    sc = ws.scene
    spite.set_arrangement({n: sc.placed(at[n], s, n) for n, s in zip(problem.names, problem.shapes)})


def inspected_edge(spite: Spite, obj: str, before: np.ndarray) -> int | None:
    """The edge an inspect stop shows: among the edges `obj` makes UNKNOWN that were VALID in `before` (the labels
    before its drag), the one whose swept volume meets it with the most boxes and nothing else (lowest index on
    a tie); None if the drag turned none."""
    labels = spite.edge_labels()
    rows = blocked_edges(spite, obj)
    rows = rows[(labels[rows] == UNKNOWN) & (before[rows] == VALID)]
    best: tuple[int, int] | None = None
    for e in rows.tolist():
        sw = edge_sweep(spite, int(e))
        if sw.blockers != (obj,):
            continue
        hits = int(np.count_nonzero(sw.hit))
        if best is None or hits > best[0]:
            best = (hits, int(e))
    return None if best is None else best[1]


def prepare(lesson: Lesson, ws: Workspace, spite: Spite) -> PreparedLesson:
    """Record the lesson's runs on `ws` (its scene) and resolve its stops; LessonError if a stop's event is not
    in its run (a solver change that moved it) or an edit names what the scene does not have."""
    if ws.scene.name != lesson.spec.scene and Path(lesson.spec.scene).stem != ws.scene.name:
        raise LessonError(f"{lesson.path}: scene: the lesson is on {lesson.spec.scene!r}, not {ws.scene.name!r}")
    problem = lesson_problem(lesson, ws)
    needed = {lesson.stop_run(s) for s in lesson.spec.stops if s.event is not None}
    if any(s.compare for s in lesson.spec.stops):
        needed |= set(lesson.run_names())
    runs = {n: record_run(ws, problem, lesson.run_config(n), spite) for n in lesson.run_names() if n in needed}
    paired = None
    if any(s.compare for s in lesson.spec.stops):
        by_alg = {r.config.algorithm: r for r in runs.values()}
        lrs, slrs = by_alg["lrs"], by_alg["slrs"]
        cfg = slrs.config
        paired = PairedRun(problem, cfg.seed, math.inf, {"lrs": lrs.events, "slrs": slrs.events},
                           {"lrs": lrs.timeline, "slrs": slrs.timeline},
                           {"lrs": lrs.end.stats, "slrs": slrs.end.stats},
                           first_divergence(lrs.events, slrs.events), first_weight_difference(lrs.events, slrs.events))
    own = spite.fresh()  # the edits' labels, from nothing remembered
    stops: list[Stop] = []
    edits: list[tuple[str, int]] = []
    unknown_after: dict[int, int] = {}
    for i, s in enumerate(lesson.spec.stops):
        where = f"stops[{i}]"
        if s.event is not None:
            edits = []  # a step shows the lesson's own problem
            run_name = lesson.stop_run(s)
            rec = runs[run_name]
            if s.compare and s.event in COMPARE_EVENTS:
                assert paired is not None
                d = paired.divergence
                if s.event == "divergence" and d is None:
                    raise LessonError(f"{lesson.path}: {where}.event: LRS and sLRS never part on this problem")
                shared = len(paired) - 1 if s.event == "end" else d
                stops.append(Stop(i, s, "compare", run_name, None, shared, (), None, None))
                continue
            k = rec.nth(s.event, s.nth)
            if k is None:
                count = sum(event_name(e) == s.event for e in rec.events)
                raise LessonError(f"{lesson.path}: {where}: run {run_name!r} has {count} {s.event!r} events, "
                                  f"not a {ordinal(s.nth)} ({len(rec.events)} steps)")
            step = rec.timeline.steps[k]
            node = rec.timeline.node_at(k, step.focus)
            obj = None if node is None or node.moved is None else problem.names[node.moved]
            if isinstance(step.event, Perturbation):
                obj = problem.names[step.event.obj]
            if s.object is not None:
                obj = _object(lesson, problem, s.object, f"{where}.object")
            stops.append(Stop(i, s, "compare" if s.compare else "step", run_name, k, k if s.compare else None,
                              (), None, obj))
            continue
        if s.drag is not None:
            _object(lesson, problem, s.drag.object, f"{where}.drag.object")
            to = _placement(lesson, ws, s.drag.to, f"{where}.drag.to")
            taken = {o for o, p in _arrangement(problem, edits).items() if p == to and o != s.drag.object}
            if taken:
                raise LessonError(f"{lesson.path}: {where}.drag.to: {s.drag.to!r} is taken by {', '.join(taken)}")
            _place(own, ws, problem, _arrangement(problem, edits))
            before = own.edge_labels().copy()
            edits = [*edits, (s.drag.object, to)]
            _place(own, ws, problem, _arrangement(problem, edits))
            after = own.edge_labels()
            unknown_after[i] = int(np.count_nonzero((before == VALID) & (after == UNKNOWN)))
            stops.append(Stop(i, s, "drag", None, None, None, tuple(edits), None, s.drag.object))
            continue
        obj = _object(lesson, problem, str(s.inspect), f"{where}.inspect")
        moved = [p for o, p in edits if o == obj]
        if not moved:
            raise LessonError(f"{lesson.path}: {where}.inspect: {obj!r} was not dragged at an earlier stop")
        undragged = [(o, p) for o, p in edits if o != obj]
        _place(own, ws, problem, _arrangement(problem, undragged))
        before = own.edge_labels().copy()
        _place(own, ws, problem, _arrangement(problem, edits))
        edge = inspected_edge(own, obj, before)
        if edge is None:
            raise LessonError(f"{lesson.path}: {where}.inspect: dragging {obj!r} turns no edge UNKNOWN")
        stops.append(Stop(i, s, "inspect", None, None, None, tuple(edits), edge, obj))
    return PreparedLesson(lesson, ws, problem, runs, stops, paired, unknown_after)


def check(prepared: PreparedLesson) -> list[str]:
    """What is wrong with the prepared lesson's stops: a step that no longer shows what its stop says it does (the
    object moved, the reason, the plan's length, the objects in the way, the nodes pruned), a drag that turns no
    edge UNKNOWN, a side-by-side stop whose runs do not part. Empty when every stop shows its event."""
    out: list[str] = []
    les = prepared.lesson
    names = prepared.problem.names
    for stop in prepared.stops:
        s, where = stop.spec, f"{les.path}: stops[{stop.index}]"
        if stop.kind == "drag" and prepared.unknown_after.get(stop.index, 0) == 0:
            out.append(f"{where}: the drag turns no VALID edge UNKNOWN")
        if stop.kind == "compare" and prepared.paired is not None and prepared.paired.divergence is None:
            out.append(f"{where}: LRS and sLRS make the same steps")
        if s.fewer_checks is not None and prepared.paired is not None:
            st = prepared.paired.stats
            other = next(a for a in ALGORITHMS if a != s.fewer_checks)
            if not st[s.fewer_checks].motion_validations < st[other].motion_validations:
                out.append(f"{where}: {s.fewer_checks} made {st[s.fewer_checks].motion_validations} edge checks, "
                           f"not fewer than {other}'s {st[other].motion_validations}")
        if stop.step is None or stop.run is None:
            continue
        rec = prepared.runs[stop.run]
        step: Step = rec.timeline.steps[stop.step]
        ev = step.event
        if event_name(ev) != s.event:
            out.append(f"{where}: step {stop.step + 1} is a {event_name(ev)!r}, not a {s.event!r}")
        if s.moves is not None and _moved(prepared, stop) != s.moves:
            out.append(f"{where}: the step moves {stop.object!r}, not {s.moves!r}")
        if s.reason is not None:
            text = f"{getattr(ev, 'reason', '')} {step.sentence}"
            if s.reason.lower() not in text.lower():
                out.append(f"{where}: the step does not say {s.reason!r} ({step.sentence})")
        if s.actions is not None:
            n = len(ev.plan.actions) if isinstance(ev, Solved) else (
                len(ev.nodes) - 1 if isinstance(ev, CandidatePlan) else None)
            if n != s.actions:
                out.append(f"{where}: the plan has {n} actions, not {s.actions}")
        if s.blockers is not None:
            got = sorted(names[j] for j in ev.blockers) if isinstance(ev, ActionFailed) else []
            if got != sorted(s.blockers):
                out.append(f"{where}: the objects in the way are {got}, not {sorted(s.blockers)}")
        if s.pruned is not None:
            k = len(ev.pruned) if isinstance(ev, ActionFailed) else 0
            if k < s.pruned:
                out.append(f"{where}: {k} nodes pruned, fewer than {s.pruned}")
    return out


def _moved(prepared: PreparedLesson, stop: Stop) -> str | None:
    """The object a step stop's event moves (the moved object of the node it is about)."""
    if stop.run is None or stop.step is None:
        return None
    tl = prepared.runs[stop.run].timeline
    step = tl.steps[stop.step]
    if isinstance(step.event, Perturbation):
        return prepared.problem.names[step.event.obj]
    node = tl.node_at(stop.step, step.focus)
    return None if node is None or node.moved is None else prepared.problem.names[node.moved]


# -- walking the stops -------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StopState:
    """The stop shown, as plain data (what a presenter publishes and a follower shows)."""

    lesson: str
    title: str
    stop: int  # 0-based
    stops: int
    kind: str
    caption: str
    run: str | None
    step: int | None
    shared_step: int | None
    camera: str | dict[str, list[float]]
    highlight: str
    object: str | None
    edge: int | None
    edits: tuple[tuple[str, str], ...]  # (object, placement name)

    def to_dict(self) -> dict[str, Any]:
        return {"lesson": self.lesson, "title": self.title, "stop": self.stop, "stops": self.stops,
                "kind": self.kind, "caption": self.caption, "run": self.run, "step": self.step,
                "shared_step": self.shared_step, "camera": self.camera, "highlight": self.highlight,
                "object": self.object, "edge": self.edge, "edits": [list(e) for e in self.edits]}


class LessonPlayer:
    """Which stop of a prepared lesson is shown; `next` / `back` / `go` move and return it."""

    def __init__(self, prepared: PreparedLesson) -> None:
        self.prepared = prepared
        self.index = 0

    def __len__(self) -> int:
        return len(self.prepared)

    @property
    def stop(self) -> Stop:
        return self.prepared.stops[self.index]

    def go(self, k: int) -> Stop:
        self.index = max(0, min(int(k), len(self) - 1))
        return self.stop

    def next(self) -> Stop:
        return self.go(self.index + 1)

    def back(self) -> Stop:
        return self.go(self.index - 1)

    @property
    def at_end(self) -> bool:
        return self.index == len(self) - 1

    def state(self) -> StopState:
        st, les = self.stop, self.prepared.lesson
        cam = st.spec.camera
        camera: str | dict[str, list[float]] = cam if isinstance(cam, str) else \
            {"position": list(cam.position), "look_at": list(cam.look_at)}
        pl = self.prepared.ws.scene.placements
        return StopState(les.name, les.title, self.index, len(self), st.kind, st.caption, st.run, st.step,
                         st.shared_step, camera, st.spec.highlight, st.object, st.edge,
                         tuple((o, pl[p].name) for o, p in st.edits))


def stop_heading(state: StopState) -> str:
    """'Stop 2 of 5' and what kind of stop it is, for the panel and the recording."""
    return f"stop {state.stop + 1} of {state.stops}"


_WORD = re.compile(r"\s+")


def one_line(text: str) -> str:
    """A caption as one line (TOML multi-line strings keep their line breaks)."""
    return _WORD.sub(" ", text).strip()
