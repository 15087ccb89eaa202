"""The workbench's rules without viser: drive `slrs_app.model.Editor` directly and check what it tells its listener.

Independent checks: placements and distances come from the scene file's grid,
SPITE's arrangement is read back from SPITE, and best paths are checked
against the roadmap's own edge list.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from slrs_app.model.editor import Editor
from slrs_app.model.latest import Latest
from slrs_app.model.rules import PoseRefused

from tests.app.editing import IMPOSSIBLE_DROPS, drop, impossible_drop


def at(editor: Editor, placement: str) -> np.ndarray:
    return editor.ws.scene.placement(placement).object_centre(editor.ws.scene.cylinder.height)


def index(editor: Editor, placement: str) -> int:
    return editor.ws.scene.placement_names().index(placement)


def spite_sees_the_layout(editor: Editor) -> None:
    assert set(editor.spite.objects) == set(editor.layout.names)
    for n in editor.layout.names:
        np.testing.assert_allclose(editor.spite.objects[n], editor.layout.centres[n])


def test_the_model_imports_without_viser() -> None:
    code = "import sys, slrs_app.model; sys.exit(1 if 'viser' in sys.modules else 0)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.parametrize("where", IMPOSSIBLE_DROPS)
def test_impossible_drops_are_refused_to_the_dragging_client_and_change_nothing(editor: Editor, where: str) -> None:
    origin = editor.layout.centres["blue"].copy()
    labels = editor.spite.edge_labels().copy()
    pose = impossible_drop(editor, where)
    drop(editor, "blue", [pose], client="tab-1")
    np.testing.assert_allclose(editor.layout.centres["blue"], origin)
    assert editor.layout.placement_of["blue"] == index(editor, "r2c2")
    np.testing.assert_array_equal(editor.spite.edge_labels(), labels)
    spite_sees_the_layout(editor)
    [(title, body, client)] = editor.listener.refusals  # type: ignore[attr-defined]
    assert (title, client) == ("Move refused", "tab-1")
    assert {"wall": "inside the wall left", "other object": "would overlap red",
            "off the shelf": "off the shelf"}[where] in body and "blue goes back" in body
    np.testing.assert_allclose(editor.listener.shown[-1]["blue"][:3, 3], origin)  # type: ignore[attr-defined]


def test_a_drop_snaps_to_the_nearest_free_placement_not_the_nearest_taken_one(editor: Editor) -> None:
    # Let green go just clear of red (r0c1), leaning towards the free r0c2: r0c1 is nearer, but taken.
    taken, free = at(editor, "r0c1"), at(editor, "r0c2")
    u = (free - taken) / np.linalg.norm(free - taken)
    v = np.array([-u[1], u[0], 0.0])
    release = taken + (2 * editor.ws.scene.cylinder.radius + 0.002) * u + 0.01 * v
    assert np.linalg.norm(release - taken) < np.linalg.norm(release - free)
    drop(editor, "green", [release])
    np.testing.assert_allclose(editor.layout.centres["green"], free)
    assert editor.layout.placement_of["green"] == index(editor, "r0c2")
    spite_sees_the_layout(editor)
    assert editor.listener.refusals == []  # type: ignore[attr-defined]
    assert editor.listener.edits == 1  # type: ignore[attr-defined]


def test_mid_drag_moves_follow_possible_poses_only(editor: Editor) -> None:
    start = editor.layout.centres["green"].copy()
    ok = start + [0.0, 0.03, 0.0]
    editor.drag("green", start, "start")
    editor.drag("green", ok, "update")
    assert editor.drag_worker.wait_idle(10.0)
    np.testing.assert_allclose(editor.layout.centres["green"], ok)
    assert editor.layout.placement_of["green"] is None  # between placements while dragged
    editor.drag("green", np.array([0.2, 0.0, start[2]]), "update")  # off the shelf: skipped
    assert editor.drag_worker.wait_idle(10.0)
    np.testing.assert_allclose(editor.layout.centres["green"], ok)
    spite_sees_the_layout(editor)


def test_free_placement_keeps_the_release_pose_and_the_solver_refuses_it(editor: Editor) -> None:
    editor.free_placement = True
    off = at(editor, "r0c4") + [0.03, -0.02, 0.0]
    drop(editor, "green", [off])
    np.testing.assert_allclose(editor.layout.centres["green"], off)
    assert editor.layout.placement_of["green"] is None
    with pytest.raises(PoseRefused, match="green stands off the placement grid"):
        editor.solver_problem()
    with pytest.raises(PoseRefused, match="cannot save: green"):
        editor.scene_spec()


def test_objects_are_added_on_free_placements_until_none_is_left_and_removed(editor: Editor) -> None:
    n_placements = len(editor.ws.scene.placements)
    added = [editor.add_object() for _ in range(n_placements - 3)]
    assert len(set(added)) == len(added) and not set(added) & {"red", "green", "blue"}
    assert editor.selected == added[-1] and editor.layout.goals[added[-1]] is None
    assert sorted(editor.layout.placement_of.values()) == list(range(n_placements))  # one per placement
    spite_sees_the_layout(editor)
    with pytest.raises(PoseRefused, match="no free placement"):
        editor.add_object()
    editor.remove_object(added[0])
    assert added[0] not in editor.layout.names and added[0] not in editor.spite.objects
    with pytest.raises(PoseRefused, match="no object named"):
        editor.remove_object(added[0])
    assert editor.listener.edits == len(added) + 1  # type: ignore[attr-defined]


def test_goals_are_set_cleared_and_never_shared(editor: Editor) -> None:
    green_goal = editor.layout.goals["green"]
    with pytest.raises(PoseRefused, match="already the goal of green"):
        editor.set_goal("red", green_goal)
    with pytest.raises(PoseRefused, match="no placement"):
        editor.set_goal("red", len(editor.ws.scene.placements))
    editor.set_goal("red", index(editor, "r0c5"))
    assert editor.layout.goals["red"] == index(editor, "r0c5")
    editor.set_goal("red", None)
    assert editor.layout.goals["red"] is None
    with pytest.raises(PoseRefused, match="red has no goal"):
        editor.solver_problem()
    # A marker click sets the selected object's goal only while 'click sets goal' is on; refusals go to the tab.
    editor.select("red")
    editor.click_placement(index(editor, "r0c4"), client="tab-2")
    assert editor.layout.goals["red"] is None
    editor.click_sets_goal = True
    editor.click_placement(index(editor, "r0c4"), client="tab-2")
    assert editor.layout.goals["red"] == index(editor, "r0c4")
    editor.click_placement(green_goal, client="tab-2")  # type: ignore[arg-type]
    assert editor.layout.goals["red"] == index(editor, "r0c4")
    assert editor.listener.refusals[-1][2] == "tab-2" and "already the goal" in editor.listener.refusals[-1][1]  # type: ignore[attr-defined]


def test_random_problems_may_have_more_objects_than_there_are_colour_names(editor: Editor) -> None:
    """A dense shelf from the Objects field: 12 objects on shelf_3x6's 16 placements, named by colour and
    then obj0, obj1, ...; each on its own placement with its own goal, and SPITE holds all of them."""
    editor.random_problem(seed=5, n_objects=12)
    p = editor.layout
    assert len(p.names) == len(set(p.names)) == 12 and "obj0" in p.names
    assert len({p.placement_of[n] for n in p.names}) == 12 and len({p.goals[n] for n in p.names}) == 12
    assert editor.solver_problem().n == 12
    spite_sees_the_layout(editor)


def test_random_problems_are_reproducible_and_reach_spite_and_the_solver(editor: Editor) -> None:
    editor.random_problem(seed=3, n_objects=4)
    first = dict(editor.layout.placement_of), dict(editor.layout.goals)
    assert editor.layout.names[:3] == ["red", "green", "blue"] and len(editor.layout.names) == 4
    spite_sees_the_layout(editor)
    editor.random_problem(seed=4, n_objects=4)
    assert (dict(editor.layout.placement_of), dict(editor.layout.goals)) != first
    editor.random_problem(seed=3, n_objects=4)
    assert (dict(editor.layout.placement_of), dict(editor.layout.goals)) == first
    prob = editor.solver_problem()
    assert list(prob.names) == editor.layout.names
    assert list(prob.start) == [editor.layout.placement_of[n] for n in prob.names]
    assert list(prob.goal) == [editor.layout.goals[n] for n in prob.names]


def test_the_best_path_joins_a_pregrasp_of_the_objects_placement_to_one_of_its_goal(editor: Editor) -> None:
    rm, g = editor.ws.roadmap, editor.ws.grasps
    # A goal red can be put on as the others stand (with the safety margin, green at r1c3 blocks every place
    # grasp at the scene's own goal r2c4, so that goal has no transfer path until green moves).
    editor.set_goal("red", index(editor, "r0c4"))
    editor.select("red")
    edges = editor.best_path_edges()
    assert edges is not None and len(edges) > 0
    np.testing.assert_array_equal(editor.listener.best[-1], edges)  # type: ignore[attr-defined]
    # Walk the edges: consecutive edges share a node, the walk starts and ends on the right pre-grasps.
    ends = [set(map(int, rm.edges[e])) for e in edges]
    starts = set(map(int, rm.pregrasp_node[g.of_placement(editor.layout.placement_of["red"])]))
    goals = set(map(int, rm.pregrasp_node[g.of_placement(editor.layout.goals["red"])]))
    node = next(iter(ends[0] & starts)) if len(edges) > 0 else None
    assert node is not None
    for e in ends:
        assert node in e
        (node,) = e - {node}
    assert node in goals
    editor.set_goal("red", None)
    assert editor.best_path_edges() is None and editor.listener.best[-1] is None  # type: ignore[attr-defined]


def test_latest_drops_stale_values_and_processes_the_newest() -> None:
    seen: list[int] = []
    gate = threading.Event()

    def slow(v: int) -> None:
        gate.wait(5.0)
        seen.append(v)

    worker: Latest[int] = Latest(slow)
    for i in range(20):
        worker.submit(i)
        time.sleep(0.001)
    gate.set()
    assert worker.wait_idle(5.0)
    assert seen[-1] == 19 and len(seen) < 20 and seen == sorted(seen)


def test_latest_never_loses_a_drag_end_to_another_objects_update() -> None:
    seen: list[tuple[str, str]] = []
    gate = threading.Event()
    started = threading.Event()

    def slow(v: tuple[str, str]) -> None:
        started.set()
        gate.wait(5.0)
        seen.append(v)

    worker: Latest[tuple[str, str]] = Latest(slow)
    worker.submit(("busy", "update"), key="busy")
    assert started.wait(5.0)  # the worker now holds "busy"; the rest queue up behind it
    worker.submit(("a", "update"), key="a")
    worker.submit(("a", "end"), key="a", final=True)
    worker.submit(("b", "update"), key="b")
    worker.submit(("a", "start"), key="a")  # a new drag of a must not swallow its previous end
    worker.submit(("b", "update2"), key="b")
    assert worker.pending() == 3
    gate.set()
    assert worker.wait_idle(5.0)
    assert ("a", "end") in seen and seen.index(("a", "end")) < seen.index(("a", "start"))
    assert ("a", "update") not in seen and ("b", "update") not in seen and ("b", "update2") in seen
    assert worker.processed == len(seen) == 4 and worker.dropped == 2


def test_a_refused_drop_never_lands_on_a_taken_placement(editor: Editor) -> None:
    # red is mid-drag (its placement looks free), another tab drops green where red came from, then red's
    # drop is refused: red must not go back onto green.
    origin = editor.layout.placement_of["red"]
    red0 = editor.layout.centres["red"].copy()
    editor.drag("red", red0, "start", "tab-1")
    editor.drag("red", at(editor, "r0c5"), "update", "tab-1")
    assert editor.drag_worker.wait_idle(10.0)
    drop(editor, "green", [red0], client="tab-2")
    assert editor.layout.placement_of["green"] == origin
    editor.drag("red", red0 + np.array([0.0, 5.0, 0.0]), "end", "tab-1")  # far off the shelf: refused
    assert editor.drag_worker.wait_idle(10.0)
    taken = [editor.layout.placement_of[n] for n in editor.layout.names]
    assert None not in taken and len(set(taken)) == len(taken), taken
    title, body, client = editor.listener.refusals[-1]  # type: ignore[attr-defined]
    assert client == "tab-1" and "red goes to the nearest free placement" in body
    spite_sees_the_layout(editor)


@pytest.mark.parametrize(("seed", "n", "match"), [(-1, 3, "Seed"), (float("nan"), 3, "Seed"), (1.5, 3, "Seed"),
                                                 (2**32, 3, "Seed"), (0, 10_000, "Objects"),
                                                 (0, float("inf"), "Objects")])
def test_random_problem_fields_out_of_range_are_refused_and_keep_the_problem(editor: Editor, seed: float, n: float,
                                                                             match: str) -> None:
    before = dict(editor.layout.placement_of), dict(editor.layout.goals)
    with pytest.raises(PoseRefused, match=match):
        editor.random_problem(seed, n)
    assert (dict(editor.layout.placement_of), dict(editor.layout.goals)) == before


def test_replay_speed_is_kept_in_range(editor: Editor) -> None:
    from slrs_app.model.replay import Replay

    r = Replay(editor, lambda q, poses: None)
    for speed, kept in [(0.0, 1.0), (float("nan"), 30.0), (1e9, 240.0), (float("inf"), 240.0), (-3.0, 1.0),
                        (12.0, 12.0)]:
        r.fps = speed  # a speed of 0 raised ZeroDivisionError in the replay thread
        assert r.fps == kept


def test_a_refused_drop_of_an_object_two_tabs_drag_at_once_still_lands_on_a_placement(editor: Editor) -> None:
    # tab-1 drags red between placements; tab-2 grabs red there (its drag starts off the grid), lets go off the
    # shelf: refused, red must not go "back" to where tab-2 picked it up, between placements.
    red0 = editor.layout.centres["red"].copy()
    editor.drag("red", red0, "start", "tab-1")
    editor.drag("red", red0 + np.array([0.0, 0.03, 0.0]), "update", "tab-1")
    assert editor.drag_worker.wait_idle(10.0)
    assert editor.layout.placement_of["red"] is None
    editor.drag("red", editor.layout.centres["red"], "start", "tab-2")
    editor.drag("red", red0 + np.array([0.0, 5.0, 0.0]), "end", "tab-2")
    assert editor.drag_worker.wait_idle(10.0)
    assert editor.layout.placement_of["red"] is not None
    np.testing.assert_allclose(editor.layout.centres["red"], red0)  # the nearest free placement: where it was
    spite_sees_the_layout(editor)


def test_footprints_overlap_agrees_with_every_pair_checked_one_by_one(ws) -> None:
    """The bounds prefilter (only pairs whose boxes meet go to fcl) must not change any answer."""
    from slrs_app.model.layout import object_pose
    from slrs_app.model.rules import CONTACT_TOL, footprints_overlap

    from slrs import Placed
    from slrs.drawing import overlap_depth

    rng = np.random.default_rng(3)
    shapes = ws.scene.shapes
    z = ws.scene.object_centres()[0, 2]

    def placed(n: int) -> list[Placed]:
        return [Placed(shapes[int(rng.integers(len(shapes)))],
                       object_pose(np.array([*rng.uniform([0.4, -0.3], [0.8, 0.3]), z]), float(rng.uniform(0, 6.3))))
                for _ in range(n)]

    a, b = placed(30), placed(30)
    got = footprints_overlap(a, b)
    want = np.array([[overlap_depth(x, y) > CONTACT_TOL for y in b] for x in a])
    assert want.any() and not want.all()  # both answers occur, so the comparison means something
    np.testing.assert_array_equal(got, want)


def test_the_timed_replay_plays_at_real_speed_and_the_raw_path_can_be_drawn_beside(ws, spite, editor: Editor) -> None:
    import math

    from slrs_app.model.replay import Replay, plan_timeline, tool_segments

    from slrs import Solved, Solver, random_problem

    problem = random_problem(ws, 3, 3)
    end = Solver(ws, problem, "slrs", math.inf, 3, spite=spite.fresh(), max_expansions=2000).run()
    assert isinstance(end, Solved)
    timed, plain = plan_timeline(ws, end.plan, timed=True), plan_timeline(ws, end.plan)
    assert plain.t is None and timed.t is not None and len(timed.t) == len(timed)
    assert timed.t[0] == 0.0 and np.all(np.diff(timed.t) >= 0) and timed.t[-1] > 1.0
    np.testing.assert_allclose(timed.q[-1], plain.q[-1])
    np.testing.assert_allclose(timed.poses[-1], plain.poses[-1])
    assert set(timed.held) == set(plain.held) and set(timed.action) == set(plain.action)
    r = Replay(editor, lambda q, poses: None, fps=20.0)
    r.load(end.plan)  # timed by default
    assert r.timeline is not None and r.timeline.t is not None
    t = r.timeline.t
    for speed in (1.0, 4.0):
        r.speed = speed
        k = r.next_frame(0)
        assert t[k] >= speed / 20.0 - 1e-9 and t[k - 1] < speed / 20.0  # one tick of real time (times speed) on
    r.speed = 0.0
    assert r.speed == 0.1 and r.next_frame(0) >= 1  # kept in range, and always moving on
    r.timed = False
    r.load(end.plan)
    assert r.timeline is not None and r.timeline.t is None and r.next_frame(0) == 1
    raw, post = tool_segments(ws, end.plan, raw=True), tool_segments(ws, end.plan)
    assert len(raw) == sum(len(m.raw_path) - 1 for a in end.plan.actions for m in a.motions)
    assert len(post) == sum(len(m.path) - 1 for a in end.plan.actions for m in a.motions) != len(raw)
