"""Driving LRS/sLRS on the edited problem: one event at a time, to the next candidate plan, or to the end.

The solver shares the editor's SPITE, so the edge colours follow the
arrangements it weighs. Each step runs under the editor's lock, so a drag or a
click never sees SPITE half-updated; a run to the end happens on a background
thread that takes the lock step by step and tells its listeners (the tree view,
the panel's read-outs) at most a few times a second, so the page never freezes.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
from slrs_app.model.editor import Editor
from slrs_app.model.timeline import ExplainContext, Landmark, SearchTimeline, Step

from slrs import (
    ActionFailed,
    ActionValidated,
    Algorithm,
    CandidatePlan,
    Event,
    Expanded,
    Failed,
    Perturbation,
    ReachabilityPruned,
    SlrsError,
    Solved,
    Solver,
    Stats,
    TreeNode,
    Weighted,
    needs_spite,
)

REFRESH_S = 0.25  # view refresh period while running in the background
JUMP_EVENTS = 20_000  # events a forward jump may run the solver for, looking for the next landmark
LOG_LINES = 200


class SolverSession:
    """One solver session on the editor's current problem; `reset` starts a fresh one."""

    def __init__(self, editor: Editor) -> None:
        self.editor = editor
        self.algorithm = "slrs"
        self.strategy = "auto"  # how objects get out of each other's way (slrs.Strategy values; auto: the default)
        self.reachability: str | None = None  # the constraint tables; None: the scene's default
        self.budget_s = 120.0
        self.seed = 0
        self.solver: Solver | None = None
        self._events: Iterator[Event] | None = None
        self.log: list[str] = []
        self.timeline: SearchTimeline | None = None  # every event of the run as a step (the panel's timeline)
        self.cursor: int | None = None  # the step the user scrubbed to; None follows the newest step
        self.result: Solved | Failed | None = None
        self.last_event: Event | None = None
        self.listeners: list[Callable[[], None]] = []  # after every step shown: the tree view, the panel's read-outs
        self._thread: threading.Thread | None = None
        self._generation = 0  # bumped by reset: a background run of an older generation stops at its next step

    # -- session ---------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    @property
    def finished(self) -> bool:
        return self.result is not None

    def reset(self) -> None:
        """Forget the current search (a background run stops at its next step) and show the edited problem again.

        Never waits for the background thread, so it is safe to call from any callback, lock held or not.
        """
        with self.editor.lock:
            self._generation += 1
            self.solver, self._events, self.result, self.last_event = None, None, None, None
            self.timeline, self.cursor = None, None
            self.log.clear()
            self._thread = None
            self.editor.resync()
        self._notify()

    def _ensure(self) -> Iterator[Event]:
        if self._events is None:
            e = self.editor
            problem = e.solver_problem()
            self.solver = Solver(e.ws, problem, self.algorithm, self.budget_s, self.seed,
                                 spite=e.spite if needs_spite(self.algorithm, self.strategy) else None,
                                 strategy=self.strategy,
                                 reachability=self.reachability)
            self._events = self.solver.events()
            self.timeline = SearchTimeline(ExplainContext.of(problem, self.algorithm, self.strategy))
            mode = self.reachability or e.ws.scene.planner.reachability
            self.log.append(f"{self.algorithm.upper()} ({self.strategy} strategy, {mode} reachability) "
                            f"on {problem.describe()}")
        return self._events

    def show_recorded(self, solver: Solver, events: list[Event], timeline: SearchTimeline) -> None:
        """Show a run recorded elsewhere (a lesson's, which bounds its runs by expansions and starts each from a
        fresh SPITE so it is the same on every machine) as this session's: its steps scrub and its tree, shelf
        and statistics show as a run's own do. The run has ended, so stepping only walks its steps."""
        with self.editor.lock:
            self._generation += 1
            self._thread = None
            self.algorithm, self.strategy = str(solver.algorithm), str(solver.strategy)
            self.seed = solver.seed
            self.solver, self._events, self.timeline, self.cursor = solver, iter(()), timeline, None
            end = events[-1] if events else None
            self.result = end if isinstance(end, Solved | Failed) else None
            self.last_event = end
            self.log[:] = [self.describe(ev) for ev in events[-LOG_LINES:]]
        self._notify()

    # -- stepping --------------------------------------------------------------------------
    def step(self) -> Event | None:
        """Advance one event (None when the run has already ended). Scrubbed back on the timeline, step
        forward through the recorded steps instead (the solver moves on once the newest is reached)."""
        if self.cursor is not None and self.timeline is not None:
            shown = self.scrub(self.cursor + 1)
            self._notify()
            return None if shown is None else shown.event
        ev = self._advance(self._generation)
        self._notify()
        return ev

    def back(self) -> Step | None:
        """Scrub one step back on the timeline (stays on the first)."""
        shown = self.scrub(max(0, self.current_step() - 1))
        self._notify()
        return shown

    def next_candidate(self) -> Event | None:
        """Advance until a candidate plan is proposed (or the run ends)."""
        ev, gen = None, self._generation
        while True:
            ev = self._advance(gen)
            if ev is None or isinstance(ev, (CandidatePlan, Solved, Failed)):
                break
        self._notify()
        return ev

    def jump(self, kind: Landmark, forward: bool = True, max_events: int = JUMP_EVENTS) -> Step | None:
        """Show the next (or previous) step of landmark `kind` from the step shown. Forward past the newest
        recorded step, the solver runs on (at most `max_events` events, never while a background run owns it)
        until one comes or the run ends. Returns the step shown, None (and nothing moves) if there is none."""
        k = self.current_step()
        tl = self.timeline
        found = None if tl is None else tl.next_landmark(k, kind, forward)
        if found is None and forward and not self.running:
            gen = self._generation
            for _ in range(max_events):
                if self._advance(gen) is None:
                    break
                tl = self.timeline
                if tl is not None and tl.steps[-1].landmark is kind:
                    found = len(tl) - 1
                    break
        if found is None:
            self._notify()
            return None
        shown = self.scrub(found)
        self._notify()
        return shown

    def run_in_background(self, on_done: Callable[[], None] | None = None) -> None:
        """Run to the end on a daemon thread (Reset or a new Run stops it)."""
        if self.running or self.finished:
            return

        gen = self._generation

        def loop() -> None:
            last = time.monotonic()
            while gen == self._generation:
                if self._advance(gen) is None or self.finished:
                    break
                if time.monotonic() - last > REFRESH_S:
                    self._notify()
                    last = time.monotonic()
            self._notify()
            if on_done is not None:
                on_done()

        self._thread = threading.Thread(target=loop, name="slrs-solver", daemon=True)
        self._thread.start()

    def wait(self, timeout: float = 120.0) -> bool:
        """Block until a background run ends (tests)."""
        t = self._thread
        if t is not None:
            t.join(timeout)
        return not self.running

    def _advance(self, generation: int) -> Event | None:
        with self.editor.lock:
            if self.finished or generation != self._generation:
                return None
            try:
                ev = next(self._ensure())
            except StopIteration:
                return None
            except SlrsError as e:  # a bad problem (no goal, ungraspable placement): end the session with it
                self.result = Failed(str(e), Stats(Algorithm(self.algorithm), reason=str(e)), 0.0)
                self.log.append(f"error: {e}")
                return None
            if isinstance(ev, (Solved, Failed)):
                self.result = ev
            self.log.append(self.describe(ev))
            if self.timeline is not None:
                self.timeline.append(ev)
            del self.log[:-LOG_LINES]
            self.last_event = ev
        return ev

    def _notify(self) -> None:
        for fn in self.listeners:
            fn()

    # -- the timeline ----------------------------------------------------------------------------
    def current_step(self) -> int:
        """The step shown: the one scrubbed to, else the newest (-1 before the first step)."""
        n = 0 if self.timeline is None else len(self.timeline)
        return n - 1 if self.cursor is None else min(self.cursor, n - 1)

    def scrub(self, k: int | None) -> Step | None:
        """Show step k (clamped); None, or the newest step, follows the run again. Returns the step shown."""
        tl = self.timeline
        if tl is None or len(tl) == 0:
            self.cursor = None
            return None
        if k is None or k >= len(tl) - 1:
            self.cursor = None
        else:
            self.cursor = max(0, int(k))
        return tl.steps[self.current_step()]

    # -- read-outs -------------------------------------------------------------------------
    def tree(self) -> list[TreeNode]:
        """Snapshots of the search tree's nodes so far (empty before the first step)."""
        with self.editor.lock:
            return [] if self.solver is None else self.solver.tree()

    def stats(self) -> Stats | None:
        """The run's statistics so far (final ones once it has ended)."""
        if self.result is not None:
            return self.result.stats
        if self.solver is None:
            return None
        return self.solver.stats()

    def describe(self, ev: Event) -> str:
        """One log line for an event, with object and placement names."""
        names = self.editor.ws.scene.placement_names()
        objs = self.solver.problem.names if self.solver else ()

        def move(n: TreeNode) -> str:
            if n.moved is None or n.from_p is None or n.to_p is None:
                return f"#{n.id} root"
            return f"#{n.id} {objs[n.moved]} {names[n.from_p]}->{names[n.to_p]}"

        match ev:
            case Expanded():
                return f"expand {move(ev.node)}"
            case ReachabilityPruned():
                return f"reach-prune {move(ev.node)}: {ev.reason}"
            case Weighted():
                lik = "" if ev.likelihood is None else f" (likelihood {ev.likelihood:.2f})"
                return f"weigh {move(ev.node)}: {ev.weight:.2f}{lik}"
            case CandidatePlan(replaces=None):
                return f"candidate plan through {len(ev.nodes) - 1} actions"
            case CandidatePlan():
                return f"shorter candidate plan through {len(ev.nodes) - 1} actions (was {ev.replaces})"
            case ActionValidated():
                return f"validated {move(ev.node)}"
            case ActionFailed(known=True):
                return f"SPITE-prune {move(ev.node)}: known to have no motion"
            case ActionFailed():
                return f"motion-prune {move(ev.node)}: {ev.reason} ({len(ev.pruned)} nodes)"
            case Perturbation():
                if ev.node is None or ev.buffer is None:
                    return f"perturb {objs[ev.obj]} from #{ev.source}: {ev.reason}"
                return f"perturb {objs[ev.obj]} from #{ev.source} to buffer {names[ev.buffer]}"
            case Solved():
                return f"SOLVED: {len(ev.plan.actions)} actions in {ev.stats.total_s:.2f} s"
            case Failed():
                return f"FAILED: {ev.reason}"
        return type(ev).__name__

    def weighted_path(self, ev: Event | None) -> np.ndarray | None:
        """Roadmap edges of SPITE's transfer path in a Weighted event (sLRS), for the highlight; None otherwise."""
        if not isinstance(ev, Weighted) or not ev.path or len(ev.path) < 2:
            return None
        rm = self.editor.ws.roadmap
        return np.array([rm.edge_of(a, b) for a, b in zip(ev.path[:-1], ev.path[1:])])
