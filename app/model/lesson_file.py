"""Lesson files: the TOML format of a lesson, read and validated, and the names its stops use for events.

A lesson is a TOML file in the `lessons/` folder shipped with the workbench (see docs/lessons.md): a scene, a
problem, the solver's settings (bounded by `max_expansions`, so every run of a lesson makes the same steps on any
machine) and an ordered list of stops. A stop names the event it shows ("the 1st failed validation" of a run,
`EVENTS`), an edit, or a side-by-side comparison. Lesson files are untrusted input: a bad one is refused with
one line naming the file, the field and the value. What a lesson's stops show is worked out by
slrs_app.model.lessons. No viser here.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from slrs import (
    ALGORITHMS,
    REACHABILITY_MODES,
    STRATEGIES,
    ActionFailed,
    ActionValidated,
    CandidatePlan,
    Event,
    Expanded,
    Perturbation,
    ReachabilityPruned,
    SlrsError,
    Solved,
    Weighted,
)

MAX_EXPANSIONS = 100_000  # the most a lesson's run may expand (a lesson opens in seconds, not hours)
CAMERAS = ("overview", "shelf", "above", "tree")  # the named views a stop may ask for (slrs_app.views.lesson)
HIGHLIGHTS = ("node", "object", "edge", "none")


class LessonError(SlrsError):
    """A lesson file that cannot be read, or whose stops do not show what they say."""


# -- the events a stop can name ---------------------------------------------------------------------------
EVENTS = ("expansion", "reachability prune", "weighing", "candidate plan", "shorter plan", "validated motion",
          "failed validation", "SPITE prune", "perturbation", "failed perturbation", "solution", "failure")
COMPARE_EVENTS = ("divergence", "end")  # where a side-by-side stop may stand besides a run's event


def event_name(ev: Event) -> str:
    """The name a lesson gives this event (one of EVENTS)."""
    if isinstance(ev, Expanded):
        return "expansion"
    if isinstance(ev, ReachabilityPruned):
        return "reachability prune"
    if isinstance(ev, Weighted):
        return "weighing"
    if isinstance(ev, CandidatePlan):
        return "candidate plan" if ev.replaces is None else "shorter plan"
    if isinstance(ev, ActionValidated):
        return "validated motion"
    if isinstance(ev, ActionFailed):
        return "SPITE prune" if ev.known else "failed validation"
    if isinstance(ev, Perturbation):
        return "failed perturbation" if ev.node is None else "perturbation"
    if isinstance(ev, Solved):
        return "solution"
    return "failure"


def ordinal(n: int) -> str:
    """1st, 2nd, 3rd, 4th, ..., 11th, 12th, 13th, 21st."""
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


# -- the file format ------------------------------------------------------------------------------------------
class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


class ProblemSpec(_Spec):
    """Which objects stand where at the start, and where they must end (placement names)."""

    objects: list[str] | None = None  # default: the scene's object names
    start: list[str] = Field(min_length=1)
    goal: list[str] = Field(min_length=1)


class RunSpec(_Spec):
    """A solver run's settings; in `[runs.NAME]`, what differs from `[solver]`."""

    algorithm: Literal[ALGORITHMS] | None = None  # type: ignore[valid-type]
    strategy: Literal[STRATEGIES] | None = None  # type: ignore[valid-type]
    reachability: Literal[REACHABILITY_MODES] | None = None  # type: ignore[valid-type]
    seed: int | None = Field(default=None, ge=0, le=2**32 - 1)
    max_expansions: int | None = Field(default=None, ge=1, le=MAX_EXPANSIONS)


class SolverSpec(RunSpec):
    algorithm: Literal[ALGORITHMS] = "slrs"  # type: ignore[valid-type]
    strategy: Literal[STRATEGIES] = "random"  # type: ignore[valid-type]
    seed: int = Field(default=0, ge=0, le=2**32 - 1)
    max_expansions: int = Field(ge=1, le=MAX_EXPANSIONS)


class DragSpec(_Spec):
    object: str
    to: str  # a placement name


class CameraSpec(_Spec):
    position: list[float] = Field(min_length=3, max_length=3)
    look_at: list[float] = Field(min_length=3, max_length=3)

    @model_validator(mode="after")
    def _finite(self) -> CameraSpec:
        if not all(math.isfinite(v) for v in self.position + self.look_at):
            raise ValueError("camera coordinates must be finite numbers")
        return self


class StopSpec(_Spec):
    """One stop: a run's event (`event`, `nth`, `run`), an edit (`drag`, `inspect`) or the two runs side by side
    (`compare`); the caption, the camera and what to highlight; and what the step must show (`moves`, `reason`,
    `actions`, `blockers`, `pruned`), which `check` verifies."""

    caption: str = Field(min_length=1, max_length=600)
    event: str | None = None
    nth: int = Field(default=1, ge=1, le=MAX_EXPANSIONS)
    run: str | None = None
    drag: DragSpec | None = None
    inspect: str | None = None  # an object: one edge it makes UNKNOWN, with its swept boxes
    compare: bool = False
    camera: Literal[CAMERAS] | CameraSpec = "overview"  # type: ignore[valid-type]
    highlight: Literal[HIGHLIGHTS] = "node"  # type: ignore[valid-type]
    object: str | None = None  # the object the stop is about, when not the step's (a highlight rings it)
    moves: str | None = None  # the step's action moves this object
    reason: str | None = None  # the event's reason (or sentence) contains this
    actions: int | None = Field(default=None, ge=0)  # a plan or candidate of this many actions
    blockers: list[str] | None = None  # the failed validation names these objects in the way
    pruned: int | None = Field(default=None, ge=1)  # a failed validation prunes at least this many nodes
    fewer_checks: Literal[ALGORITHMS] | None = None  # type: ignore[valid-type]  # side by side: whose run ends with
    # fewer exact edge checks

    @model_validator(mode="after")
    def _one_kind(self) -> StopSpec:
        kinds = [k for k, v in (("event", self.event), ("drag", self.drag), ("inspect", self.inspect)) if v]
        if len(kinds) != 1:
            raise ValueError(f"a stop names exactly one of event, drag or inspect (this one: {kinds or 'none'})")
        if self.compare and self.event is None:
            raise ValueError("a side-by-side stop (compare = true) names an event")
        allowed = EVENTS + COMPARE_EVENTS if self.compare else EVENTS
        if self.event is not None and self.event not in allowed:
            raise ValueError(f"unknown event {self.event!r} (one of {', '.join(allowed)})")
        return self


class LessonSpec(_Spec):
    title: str = Field(min_length=1, max_length=120)
    summary: str = Field(default="", max_length=1000)
    scene: str = Field(min_length=1, max_length=200)
    problem: ProblemSpec
    solver: SolverSpec
    runs: dict[str, RunSpec] = Field(default_factory=dict)
    stops: list[StopSpec] = Field(min_length=1, max_length=100)

    @model_validator(mode="after")
    def _runs_named(self) -> LessonSpec:
        names = set(self.runs) or {"main"}
        for i, stop in enumerate(self.stops):
            if stop.run is not None and stop.run not in names:
                raise ValueError(f"stops[{i}].run: no run {stop.run!r} (runs: {', '.join(sorted(names))})")
            if stop.compare and sorted(self._run(n).algorithm for n in names) != sorted(ALGORITHMS):
                raise ValueError(f"stops[{i}]: a side-by-side stop needs exactly one LRS and one sLRS run")
        return self

    def _run(self, name: str) -> RunConfig:
        over = self.runs.get(name, RunSpec())
        base = self.solver
        return RunConfig(name, over.algorithm or base.algorithm, over.strategy or base.strategy,
                         over.reachability or base.reachability, base.seed if over.seed is None else over.seed,
                         over.max_expansions or base.max_expansions)


@dataclass(frozen=True)
class RunConfig:
    """One solver run of a lesson, its settings complete."""

    name: str
    algorithm: str
    strategy: str
    reachability: str | None  # None: the scene's own
    seed: int
    max_expansions: int


def _field(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


def _value(v: object) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


@dataclass(frozen=True)
class Lesson:
    """A lesson file, read and checked (its problem is checked against the scene when it is prepared)."""

    name: str
    path: str
    spec: LessonSpec

    @property
    def title(self) -> str:
        return self.spec.title

    def run_names(self) -> list[str]:
        return list(self.spec.runs) or ["main"]

    def run_config(self, name: str) -> RunConfig:
        return self.spec._run(name)

    def stop_run(self, stop: StopSpec) -> str:
        """The run a stop's event is in (the lesson's first run unless it names one)."""
        return stop.run or self.run_names()[0]


def parse_lesson(text: str, where: str, name: str | None = None) -> Lesson:
    """A lesson from TOML text; `where` names the file in errors (LessonError: one line, file, field, value)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise LessonError(f"{where}: not a TOML file ({e})") from None
    try:
        spec = LessonSpec.model_validate(data)
    except ValidationError as e:
        err = e.errors()[0]
        msg = err["msg"].removeprefix("Value error, ")
        loc = _field(err["loc"])
        got = "" if err["type"] == "missing" else f" (got {_value(err.get('input'))})"
        raise LessonError(f"{where}: {loc}: {msg}{got}") from None
    stem = name if name is not None else Path(where).stem
    return Lesson(stem, where, spec)


def lessons_dir() -> Path:
    """The folder of the shipped lessons (data of the slrs_app package)."""
    return Path(str(resources.files("slrs_app") / "lessons"))


def lesson_names() -> list[str]:
    """The shipped lessons' names, in the order their file names sort (a number prefix orders them)."""
    return sorted(p.stem for p in lessons_dir().glob("*.toml"))


def load_lesson(name_or_path: str | Path) -> Lesson:
    """A shipped lesson by name, or a lesson file by path."""
    p = Path(name_or_path)
    if p.suffix != ".toml":
        names = lesson_names()
        matches = [n for n in names if n == str(name_or_path) or n.split("-", 1)[-1] == str(name_or_path)]
        if not matches:
            raise LessonError(f"no lesson {str(name_or_path)!r} (lessons: {', '.join(names)})")
        p = lessons_dir() / f"{matches[0]}.toml"
    if not p.is_file():
        raise LessonError(f"{p}: no such lesson file")
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise LessonError(f"{p}: cannot read the lesson ({e})") from None
    return parse_lesson(text, str(p), p.stem)

