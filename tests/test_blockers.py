"""Blockers of failed motions: named, learned as "clear these first", and planned around."""

from __future__ import annotations

from slrs.rearrange.constraints import Reachability
from slrs.rearrange.events import ActionFailed, Solved
from slrs.rearrange.motion import MotionFailure, MotionStage, verify_actions
from slrs.rearrange.problem import problem_from_names
from slrs.rearrange.solver import Solver
from slrs.rearrange.staged import StagedPlanner, possible
from slrs.rearrange.taskmodel import TaskModel

# A deep in the shelf, C and D in the front row; every object moves one column.
THREE = (["r2c1", "r0c5", "r0c0"], ["r2c2", "r0c4", "r0c1"])


def _placement(ws, name: str) -> int:
    return next(p.index for p in ws.scene.placements if p.name == name)


def test_staged_planner_clears_the_learned_blockers_before_the_move(ws) -> None:
    """Told that A may not leave its placement while r0c5 is occupied, the planner moves C (on r0c5)
    out first; without that, A's deep goal is filled first (so the test sees the difference)."""
    problem = problem_from_names(ws, *THREE, names=["A", "C", "D"])
    task = TaskModel(Reachability(ws.grasps, problem.goal, problem.shapes))
    start, a_at, c_at = tuple(problem.start), _placement(ws, "r2c1"), _placement(ws, "r0c5")

    free = StagedPlanner(task).plan(start)
    assert free is not None and free[0][0] == 0  # A first

    def clear(o: int, frm: int, to: int) -> int:
        return 1 << c_at if (o, frm) == (0, a_at) else 0

    def allowed(o: int, frm: int, to: int, occ: int) -> bool:
        return not clear(o, frm, to) & occ

    moves = StagedPlanner(task, allowed=allowed, clear=clear).plan(start)
    assert moves is not None and possible(task, start, moves, allowed)
    first_a = next(i for i, (o, _) in enumerate(moves) if o == 0)
    assert any(o == 1 for o, _ in moves[:first_a])  # C has left r0c5 before A moves


class _NamedBlocker:
    """Stands in for BlockerFinder: names r0c5 as the transit's blocker."""

    def __init__(self, placement: int) -> None:
        self.placement, self.calls = placement, 0

    def transit(self, arr, robot, o) -> int:
        self.calls += 1
        return 1 << self.placement

    def transfer(self, arr, o, to) -> int:
        return 0


def test_solver_learns_a_named_blocker_and_never_retries_while_it_stays(ws) -> None:
    """A's transit "fails" while anything stands on r0c5 (the motion layer is wrapped). The failure is
    reported with its blocker, and A is not tried again from there until r0c5 is empty, although the
    other objects' moves change the occupancy around it; the plan is still re-checked exactly."""
    from app.model.timeline import ExplainContext, explain

    problem = problem_from_names(ws, *THREE, names=["A", "C", "D"])
    a_at, c_at = _placement(ws, "r2c1"), _placement(ws, "r0c5")
    solver = Solver(ws, problem, "lrs", strategy="staged")
    finder = _NamedBlocker(c_at)
    solver._blocker_finder = finder  # type: ignore[assignment]
    real, blocked_tries = solver.motion.move, []

    def move(arr, robot, o, to, deadline, prefer=None):
        if o == 0 and arr[0] == a_at and c_at in arr:
            blocked_tries.append(arr)
            return MotionFailure(MotionStage.TRANSIT, "blocked by the test")
        return real(arr, robot, o, to, deadline, prefer)

    solver.motion.move = move  # type: ignore[method-assign]
    events = list(solver.events())
    end = events[-1]
    assert isinstance(end, Solved), end
    assert len(blocked_tries) == 1 and finder.calls == 1
    fails = [e for e in events if isinstance(e, ActionFailed)]
    assert len(fails) == 1 and fails[0].blockers == (1,)
    assert end.stats.learned_blockers == 1 and end.stats.blocker_resets == 0
    assert verify_actions(ws, problem, end.plan.actions) == []
    ctx = ExplainContext.of(problem, "lrs", "staged")
    text = explain(fails[0], ctx)
    assert "in its way: C" in text and "blocked by the test" in text
