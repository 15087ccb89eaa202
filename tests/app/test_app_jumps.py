"""Jumping to what matters on the timeline (app/model/timeline.py, SolverSession.jump): each step knows whether it
is a candidate plan, a failed validation, a SPITE prune, a perturbation or a solution; next / previous of a kind
and the filtered list agree with a plain scan of the steps; a forward jump runs the solver on until one comes."""

from __future__ import annotations

import math

import pytest
from slrs_app.model.editor import Editor
from slrs_app.model.session import SolverSession
from slrs_app.model.timeline import LANDMARKS, ExplainContext, Landmark, SearchTimeline, landmark_of
from slrs_app.panels.timeline import JUMPS, jump_hint, jump_labels, keys_script, landmarks_html

from slrs import ActionFailed, CandidatePlan, Perturbation, Solved, Solver, random_problem
from slrs.spite.labels import Spite
from tests.app.editing import Recorder


@pytest.fixture(scope="module")
def lrs_run(ws) -> SearchTimeline:
    """LRS on 5 random objects (seed 29): candidate plans, failed validations, perturbations and a solution."""
    problem = random_problem(ws, 5, seed=29)
    solver = Solver(ws, problem, "lrs", math.inf, 0, max_expansions=80,
                    strategy="random")  # a work bound (needs 17)
    tl = SearchTimeline(ExplainContext.of(problem, "lrs"))
    for ev in solver.events():
        tl.append(ev)
    return tl


@pytest.fixture(scope="module")
def slrs_front_run(front_ws) -> SearchTimeline:
    """sLRS in the paper's regime on shelf_3x6_front (seed 39): moves pruned from SPITE's remembered results."""
    problem = random_problem(front_ws, 3, seed=39)
    solver = Solver(front_ws, problem, "slrs", math.inf, 39, spite=Spite.build(front_ws), reachability="grasp",
                    max_expansions=60, strategy="random")  # (needs 15)
    tl = SearchTimeline(ExplainContext.of(problem, "slrs"))
    for ev in solver.events():
        tl.append(ev)
    return tl


def _expected(ev: object) -> Landmark | None:
    if isinstance(ev, CandidatePlan):
        return Landmark.CANDIDATE
    if isinstance(ev, ActionFailed):
        return Landmark.SPITE_PRUNE if ev.known else Landmark.FAILED
    if isinstance(ev, Perturbation):
        return Landmark.PERTURB
    if isinstance(ev, Solved):
        return Landmark.SOLUTION
    return None


@pytest.mark.parametrize("run", ["lrs_run", pytest.param("slrs_front_run", marks=pytest.mark.slow)])
def test_every_step_knows_its_landmark_and_jumps_match_a_scan(run: str, request: pytest.FixtureRequest) -> None:
    tl: SearchTimeline = request.getfixturevalue(run)
    assert all(s.landmark is _expected(s.event) is landmark_of(s.event) for s in tl.steps)
    present = {s.landmark for s in tl.steps} - {None}
    want = {Landmark.CANDIDATE, Landmark.SOLUTION} | ({Landmark.FAILED, Landmark.PERTURB} if run == "lrs_run"
                                                      else {Landmark.SPITE_PRUNE})
    assert want <= present, present
    n = len(tl)
    for kind in LANDMARKS:
        idx = [s.index for s in tl.steps if s.landmark is kind]
        assert [s.index for s in tl.landmarks([kind])] == idx
        for k in range(-1, n + 1):
            assert tl.next_landmark(k, kind) == next((i for i in idx if i > k), None), (kind, k)
            assert tl.next_landmark(k, kind, forward=False) == next((i for i in reversed(idx) if i < k), None)
            assert tl.landmark_rank(k, kind) == (sum(i <= k for i in idx), len(idx))
    # The filtered list holds every landmark and nothing else, in timeline order.
    listed = tl.landmarks()
    assert [s.index for s in listed] == [s.index for s in tl.steps if s.landmark is not None]
    assert [s.index for s in tl.landmarks([Landmark.SOLUTION, Landmark.CANDIDATE])] == \
        [s.index for s in tl.steps if s.landmark in (Landmark.SOLUTION, Landmark.CANDIDATE)]


def test_the_panels_list_shows_only_landmarks_and_marks_the_step_shown(lrs_run: SearchTimeline) -> None:
    tl = lrs_run
    marks = tl.landmarks()
    k = marks[1].index
    page = landmarks_html(tl, k)
    assert page.count("<div style=\"margin-bottom") == min(len(marks), 40)
    assert f"{k + 1}. " in page and "font-weight:bold" in page
    ordinary = next(s for s in tl.steps if s.landmark is None)
    assert f">{ordinary.index + 1}. " not in page
    hint = jump_hint(tl, k)
    at, total = tl.landmark_rank(k, Landmark.CANDIDATE)
    assert f"candidate {at} of {total}" in hint
    # Every jump button's text is unique (the keys find buttons by their text), and every key is in the script.
    labels = [t for kind in LANDMARKS for t in jump_labels(kind)]
    assert len(set(labels)) == len(labels)
    script = keys_script()
    assert all(f'"{key}"' in script for _, key in JUMPS.values())


@pytest.mark.slow
def test_session_jump_runs_the_solver_on_to_the_next_landmark_and_back(ws, spite) -> None:
    editor = Editor(ws, spite, Recorder())
    editor.random_problem(0, 5)
    s = SolverSession(editor)
    s.algorithm, s.strategy, s.seed = "lrs", "random", 0
    step = s.jump(Landmark.PERTURB)  # from nothing recorded: the solver runs until an object is perturbed
    assert step is not None and step.landmark is Landmark.PERTURB
    tl = s.timeline
    assert tl is not None and s.current_step() == step.index == len(tl) - 1
    assert not any(x.landmark is Landmark.PERTURB for x in tl.steps[:-1])
    second = s.jump(Landmark.PERTURB)  # the solver runs on to the next one
    assert second is not None and second.index > step.index and second.index == len(tl) - 1
    back = s.jump(Landmark.PERTURB, forward=False)  # back through the recorded steps only
    assert back is not None and back.index == step.index
    assert s.current_step() == step.index and len(tl) == second.index + 1
    assert s.jump(Landmark.PERTURB, forward=False) is None and s.current_step() == step.index
    solution = s.jump(Landmark.SOLUTION)
    assert solution is not None and isinstance(solution.event, Solved) and s.finished
    assert s.jump(Landmark.SOLUTION) is None  # nothing after the end: the step shown stays
    assert s.current_step() == solution.index
