"""LRS and sLRS (Markowicz et al., II.B-II.D): a lazy search over arrangements, as an event stream.

`Solver` is the query a caller makes: it checks the options, builds the search core
(slrs.rearrange.search) with the chosen strategy and drives it. Where each part lives:

- the tree, its queue, statistics, time and weighing (LRS weighs every action 1, sLRS by SPITE):
  slrs.rearrange.search;
- candidate validation by the lazy motion layer, motion prunes: slrs.rearrange.validation;
- moves learned to fail and the blockers named for them: slrs.rearrange.learning;
- the plan-shortening pass and the probe for the task optimum: slrs.rearrange.shortening;
- the strategies (`strategy`), one module each in slrs.rearrange.strategies, listed with the
  algorithms in slrs.rearrange.registry: "random" (LRS's depth-first search with random
  perturbations, the baseline), "spite" (perturbations whose object and buffer SPITE chooses),
  "buffers" (a best-first search with buffer moves as actions) and "staged" (goal-by-goal task plans).

`reachability` chooses the constraint tables ("approach", the default, or "grasp",
the paper's); with "grasp", sLRS's SPITE estimate covers the whole action (transit,
approaches and transfer), since the tables no longer vouch for the approaches.

`Solver.events()` yields one typed event per step, so a caller (the workbench)
can drive it one event at a time; `Solver.run()` drives it to the end, and
`Solver.stats()` is a snapshot of the statistics at any point. sLRS needs a
SPITE built by the caller (`Spite.build(ws)`), which it then updates.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from importlib import import_module
from typing import TYPE_CHECKING

from slrs.core.errors import SlrsError
from slrs.rearrange.constraints import REACHABILITY_MODES
from slrs.rearrange.events import NO_PLAN, Event, Failed, FailureKind, NodeStatus, Solved, Stats, TreeNode
from slrs.rearrange.motion import BudgetExceeded
from slrs.rearrange.postprocess import postprocess_solved
from slrs.rearrange.problem import Problem
from slrs.rearrange.registry import ALGORITHMS, STRATEGIES, Algorithm, Strategy, resolve_strategy
from slrs.rearrange.search import SearchCore, SearchStrategy
from slrs.workspace import Workspace

if TYPE_CHECKING:
    from slrs.spite.labels import Spite

# The statuses under their old names (the workbench imports these).
OPEN, EXPANDED, REACH_PRUNED, MOTION_PRUNED = (NodeStatus.OPEN, NodeStatus.EXPANDED, NodeStatus.REACH_PRUNED,
                                               NodeStatus.MOTION_PRUNED)
SPITE_PRUNED = NodeStatus.SPITE_PRUNED
CANDIDATE, VALIDATED, PERTURBATION = NodeStatus.CANDIDATE, NodeStatus.VALIDATED, NodeStatus.PERTURBATION


def strategy_class(strategy: Strategy) -> type[SearchStrategy]:
    """The class the registry names for a strategy ("auto": for the one it stands for; its module is imported on
    first use)."""
    strategy = resolve_strategy(strategy)
    module, _, name = strategy.info.target.partition(":")
    cls = getattr(import_module(module), name)
    if not (isinstance(cls, type) and issubclass(cls, SearchStrategy)):
        raise SlrsError(f"strategy {strategy.value!r}: {strategy.info.target} is not a SearchStrategy")
    return cls


class Solver:
    """One LRS or sLRS query. Deterministic given the seed (unless the budget cuts it short).

    With `postprocess` (the default) the reported plan's motions are shortcut and smoothed, each new piece
    proven free in continuous time (slrs.rearrange.postprocess); its cost is in the statistics' postprocess_*
    keys, apart from the search's times and counts. Each motion keeps its roadmap path as `raw_path`.

    sLRS needs `spite`, a SPITE of the same workspace (`Spite.build(ws)`); the solver moves its
    objects as it goes. LRS ignores it (unless the strategy needs one: "spite"). The default strategy,
    "auto", runs the one the registry names for it (`staged`; `Solver.strategy` and the statistics say which);
    "random" is LRS's perturbations, the paper's baseline.
    """

    def __init__(self, ws: Workspace, problem: Problem, algorithm: str = "slrs", budget_s: float = 30.0,
                 seed: int = 0, spite: Spite | None = None, max_perturbations: int | None = None,
                 strategy: str = "auto", reachability: str | None = None,
                 max_expansions: int | None = None, postprocess: bool = True) -> None:
        if algorithm not in ALGORITHMS:
            raise SlrsError(f"unknown algorithm {algorithm!r} (choose one of {', '.join(ALGORITHMS)})")
        if strategy not in STRATEGIES:
            raise SlrsError(f"unknown strategy {strategy!r} (choose one of {', '.join(STRATEGIES)})")
        mode = ws.scene.planner.reachability if reachability is None else reachability
        if mode not in REACHABILITY_MODES:
            raise SlrsError(f"unknown reachability mode {mode!r} (choose one of {', '.join(REACHABILITY_MODES)})")
        if not budget_s > 0:
            raise SlrsError(f"time budget must be positive, got {budget_s}")
        if max_expansions is not None and max_expansions <= 0:
            raise SlrsError(f"expansion budget must be positive, got {max_expansions}")
        self.algorithm, self.strategy = Algorithm(algorithm), resolve_strategy(strategy)
        if self.algorithm.info.needs_spite and spite is None:
            raise SlrsError(f"{self.algorithm.info.label} needs a SPITE of the workspace: "
                            f"Solver(ws, problem, {self.algorithm.value!r}, spite=Spite.build(ws))")
        if self.strategy.info.needs_spite and spite is None:
            raise SlrsError(f"the {self.strategy.value!r} strategy needs a SPITE of the workspace: "
                            f"Solver(..., spite=Spite.build(ws))")
        self.ws, self.problem = ws, problem
        if max_perturbations is None:  # the scene's limit (planner.max_perturbations, 100 unless it says)
            max_perturbations = ws.scene.planner.max_perturbations
        self.budget_s, self.seed, self.max_perturbations = float(budget_s), int(seed), int(max_perturbations)
        # A bound on the search's work (Stats.expansions) that, unlike the time budget, does not depend on the
        # machine's load: a query that passes it fails as one that runs out of time does. It is checked where the
        # time is (between steps, and every 256 A* expansions while the staged planner plans), so a query may
        # go a little past it, by the same amount on every run.
        self.max_expansions = max_expansions
        self.postprocess = bool(postprocess)
        self.core = SearchCore(ws, problem, self.algorithm, self.strategy.value, strategy_class(self.strategy),
                               spite, mode, self.budget_s, self.seed, self.max_perturbations, max_expansions)
        core = self.core
        self.reach, self.task, self.validator, self.spite, self.motion = (core.reach, core.task, core.validator,
                                                                          core.spite, core.motion)
        self.nodes = core.nodes  # the search tree, by id (the same dict the search fills)
        self._final: Stats | None = None

    # -- public ----------------------------------------------------------------------------

    def events(self) -> Iterator[Event]:
        """The solver's work, one event at a time; the last event is Solved or Failed.

        Time spent by the caller between events (a user stepping in the workbench) does not
        count against the budget or in the statistics.
        """
        core = self.core
        if core.started:
            raise SlrsError("a Solver runs once; make a new one for another query")
        core.start()
        inner = core.strategy.search(core.root())
        while True:
            try:
                event = next(inner)
            except StopIteration as end:  # the search returned its final event
                yield self._end(end.value)
                return
            except BudgetExceeded:
                yield self._end(core.failed(NO_PLAN, FailureKind.BUDGET))
                return
            core.pause()
            yield event
            core.resume()

    def run(self) -> Solved | Failed:
        """Drive the search to the end and return its final event."""
        end: Solved | Failed | None = None
        for event in self.events():
            if isinstance(event, Solved | Failed):
                end = event
        assert end is not None, "events() always ends with Solved or Failed"
        return end

    def tree(self) -> list[TreeNode]:
        """Snapshots of every node created so far, by id."""
        return [n.snapshot() for n in self.nodes.values()]

    def stats(self) -> Stats:
        """The statistics so far (a copy): while the run is paused between events, or final once it ended.

        Times count only the solver's own work, not the caller's pauses.
        """
        if self._final is not None:
            return replace(self._final)
        return self.core.snapshot_stats()

    def _end(self, final: Solved | Failed) -> Solved | Failed:
        if isinstance(final, Solved) and self.postprocess:
            final = postprocess_solved(self.ws, final, self.seed)
        self._final = final.stats
        return final
