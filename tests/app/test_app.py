"""Server-side tests of the workbench: drive GUI handles and drag callbacks, then read the scene state.

No browser: GUI buttons fire their callbacks synchronously when their value is
assigned, and drags go through the same entry point the gizmo callback uses.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest
import viser
from slrs_app.model.editor import Editor
from slrs_app.model.files import bundled_scene
from slrs_app.views.roadmap import LINE_COLORS, edge_polylines
from slrs_app.workbench import Workbench
from viser._gui_handles import UploadedFile

from slrs.model.scene import SCENES_DIR, load_scene
from slrs.rearrange.events import Solved
from slrs.spite.labels import VALID, Spite
from slrs.workspace import Workspace
from tests.app.editing import IMPOSSIBLE_DROPS, drop, impossible_drop


def click(button: viser.GuiButtonHandle) -> None:
    button.value = True  # runs the on_click callbacks synchronously, as a click would (with no client)


def upload(bench: Workbench, name: str, content: bytes) -> None:
    """What viser does when a tab uploads a file: the upload button's callbacks, with the file as its value."""
    event = SimpleNamespace(client=None, client_id=None, target=SimpleNamespace(value=UploadedFile(name, content)))
    for cb in bench.scene_tab.upload._impl.update_cb:
        cb(event)


def free_spot(editor: Editor, name: str) -> int:
    """A placement no object stands on, as far as possible from `name` (so the move changes many labels)."""
    C = editor.ws.scene.object_centres()
    taken = {p for n, p in editor.layout.placement_of.items()}
    free = [i for i in range(len(C)) if i not in taken]
    return max(free, key=lambda i: np.linalg.norm(C[i] - editor.layout.centres[name]))


def test_drag_recolours_edges_and_gripper_paths_through_the_object_are_not_valid(fresh_bench: Workbench) -> None:
    e = fresh_bench.editor
    rv = fresh_bench.roadmap_view
    fresh_bench.roadmap_tab.toggles[VALID].value = True  # draw every edge (valid ones start hidden)
    assert len(rv.edges.points) == rv.segment_count
    before = rv.edge_colors().copy()
    sends = rv.sends
    target = free_spot(e, "red")
    C = e.ws.scene.object_centres()
    path = [e.layout.centres["red"] + t * (C[target] - e.layout.centres["red"]) for t in np.linspace(0.1, 1, 8)]
    drop(e, "red", path)
    after = rv.edge_colors()
    assert rv.sends > sends
    assert np.any(np.any(after != before, axis=1)), "no edge changed colour after the drag"
    np.testing.assert_allclose(e.layout.centres["red"], C[target])
    # Independent geometry: an edge whose gripper point passes inside the cylinder cannot be VALID.
    cyl = e.ws.scene.cylinder
    pts, owner = edge_polylines(e.ws, np.arange(len(e.ws.roadmap.edges)), 64)
    d = pts[:, 0] - C[target]
    inside = (np.hypot(d[:, 0], d[:, 1]) < cyl.radius) & (np.abs(d[:, 2]) < cyl.height / 2)
    through = np.unique(owner[inside])
    assert len(through) > 0
    seg_colors = after[np.isin(rv.owner, through)]
    assert not np.any(np.all(seg_colors == LINE_COLORS[VALID], axis=1))


def test_drop_snaps_to_the_nearest_free_placement(fresh_bench: Workbench) -> None:
    e = fresh_bench.editor
    C = e.ws.scene.object_centres()
    target = free_spot(e, "green")
    off = C[target] + [0.03, -0.02, 0.0]
    drop(e, "green", [off])
    np.testing.assert_allclose(e.layout.centres["green"], C[target])
    np.testing.assert_allclose(fresh_bench.scene_view.controls["green"].position, C[target])
    np.testing.assert_allclose(e.spite.objects["green"], C[target])
    assert e.layout.placement_of["green"] == target


def test_free_placement_keeps_the_release_pose(fresh_bench: Workbench) -> None:
    e = fresh_bench.editor
    fresh_bench.scene_tab.free.value = True
    C = e.ws.scene.object_centres()
    off = C[free_spot(e, "green")] + [0.03, -0.02, 0.0]
    drop(e, "green", [off])
    np.testing.assert_allclose(e.layout.centres["green"], off)
    assert e.layout.placement_of["green"] is None


@pytest.mark.parametrize("where", IMPOSSIBLE_DROPS)
def test_impossible_drops_are_refused_and_the_object_returns(fresh_bench: Workbench, where: str) -> None:
    e = fresh_bench.editor
    origin = e.layout.centres["blue"].copy()
    labels = e.spite.edge_labels().copy()
    pose = impossible_drop(e, where)
    drop(e, "blue", [origin + 0.3 * (pose - origin), pose])
    np.testing.assert_allclose(e.layout.centres["blue"], origin)
    np.testing.assert_allclose(fresh_bench.scene_view.controls["blue"].position, origin)
    np.testing.assert_allclose(e.spite.objects["blue"], origin)
    np.testing.assert_array_equal(e.spite.edge_labels(), labels)
    assert fresh_bench.messages and fresh_bench.messages[-1][0] == "Move refused"
    said = {"wall": "wall", "other object": "overlap", "off the shelf": "off the shelf"}[where]
    assert said in fresh_bench.messages[-1][1]


def test_step_adds_tree_nodes_and_run_solves_and_replay_moves_the_robot(fresh_bench: Workbench) -> None:
    e, tree = fresh_bench.editor, fresh_bench.tree_view
    assert len(tree.nodes) == 0
    click(fresh_bench.solver_tab.step_btn)
    n1 = len(tree.nodes)
    click(fresh_bench.solver_tab.step_btn)
    click(fresh_bench.solver_tab.step_btn)
    assert n1 >= 1 and len(tree.nodes) > n1
    assert len(tree.colors()) == len(tree.nodes)
    click(fresh_bench.solver_tab.run_btn)
    assert fresh_bench.session.wait(120.0)
    res = fresh_bench.session.result
    assert isinstance(res, Solved), res
    assert not fresh_bench.replay_tab.play_btn.disabled and fresh_bench.replay_tab.scrub.max > 1
    # Scrub to the middle of the first carrying motion: robot moved, the held object rides on the tool.
    tl = fresh_bench.replay.timeline
    k = int(np.flatnonzero(tl.held >= 0)[len(np.flatnonzero(tl.held >= 0)) // 2])
    fresh_bench.replay_tab.scrub.value = k
    np.testing.assert_allclose(fresh_bench.scene_view.robot_q, tl.q[k])
    assert not np.allclose(tl.q[k], e.ws.home)
    held = tl.names[tl.held[k]]
    tool = e.ws.robot.fk(tl.q[k][None], [e.ws.robot.tool_link])[0, 0]
    np.testing.assert_allclose(fresh_bench.scene_view.controls[held].position, (tool @ e.ws.held.tool_T_object)[:3, 3],
                               atol=1e-9)
    # The replay is the trajectory timed within the arm's limits; the raw and post-processed paths can be drawn.
    assert tl.t is not None and "within the joint limits" in fresh_bench.replay_tab.replay_info.content
    fresh_bench.replay_tab.show_raw.value = True
    assert fresh_bench.plan_paths_shown
    fresh_bench.replay_tab.show_raw.value = False
    # The last frame puts every object on its goal.
    fresh_bench.replay_tab.scrub.value = len(tl) - 1
    C = e.ws.scene.object_centres()
    for name, goal in zip(res.plan.problem.names, res.plan.problem.goal):
        np.testing.assert_allclose(fresh_bench.scene_view.controls[name].position, C[goal], atol=1e-9)
    # Reset empties the tree and puts the objects back on the edited problem.
    click(fresh_bench.solver_tab.reset_btn)
    assert len(tree.nodes) == 0
    for name in e.layout.names:
        np.testing.assert_allclose(fresh_bench.scene_view.controls[name].position, e.layout.centres[name])


def test_the_solver_tab_runs_the_chosen_strategy_and_reachability_tables(fresh_bench: Workbench) -> None:
    """A non-monotone pair (A waits for B to leave its goal; B cannot be placed behind A): the staged
    strategy finds the 3-action optimum without a perturbation, in the grasp tables chosen in the tab;
    back on LRS's random perturbations and the scene's tables, the same problem needs perturbations."""
    e, tab = fresh_bench.editor, fresh_bench.solver_tab
    assert tab.strategy is not None and tab.reachability is not None
    names = e.ws.scene.placement_names()
    e.set_problem(["A", "B"], [names.index("r1c2"), names.index("r0c2")], [names.index("r0c2"), names.index("r2c2")])
    tab.algorithm.value = "lrs"
    tab.strategy.value = "staged"
    tab.reachability.value = "grasp"
    click(tab.run_btn)
    assert fresh_bench.session.wait(120.0)
    res = fresh_bench.session.result
    assert isinstance(res, Solved), res
    s = res.stats
    assert (s.algorithm, s.strategy, s.reachability) == ("lrs", "staged", "grasp")
    assert s.plan_length == s.task_optimum == 3 and s.perturbations == 0
    assert "staged, grasp" in tab.stats_md.content and "3 (lower bound 3, the shortest possible" in tab.stats_md.content
    tab.strategy.value = "random"
    tab.reachability.value = "scene default"
    assert fresh_bench.session.result is None  # a changed setting starts a fresh session
    click(tab.run_btn)
    assert fresh_bench.session.wait(120.0)
    res = fresh_bench.session.result
    assert isinstance(res, Solved), res
    assert (res.stats.strategy, res.stats.reachability) == ("random", e.ws.scene.planner.reachability)
    assert res.stats.perturbations >= 1


def test_goals_random_problem_and_scene_file_round_trip(fresh_bench: Workbench, tmp_path) -> None:
    e = fresh_bench.editor
    e.select("red")
    taken = e.layout.goals["green"]
    with pytest.raises(Exception, match="already the goal of green"):
        e.set_goal("red", taken)
    fresh_bench.scene_tab.problem_seed.value = 7
    click(fresh_bench.scene_tab.random)
    first = dict(e.layout.placement_of), dict(e.layout.goals)
    click(fresh_bench.scene_tab.random)
    assert (dict(e.layout.placement_of), dict(e.layout.goals)) == first  # same seed, same problem
    name, content = e.scene_file()  # what Save sends to the browser; nothing is written on the server
    (tmp_path / name).write_bytes(content)
    scene = load_scene(tmp_path / name)
    pl = e.ws.scene.placements
    assert scene.object_names == e.layout.names
    assert [pl[i].name for i in scene.start] == [pl[e.layout.placement_of[n]].name for n in e.layout.names]
    assert [pl[i].name for i in scene.goal] == [pl[e.layout.goals[n]].name for n in e.layout.names]


def test_add_and_remove_objects_reach_spite(fresh_bench: Workbench) -> None:
    e = fresh_bench.editor
    click(fresh_bench.scene_tab.add_obj)
    name = e.selected
    assert name not in ("red", "green", "blue") and name in e.spite.objects
    assert name in fresh_bench.scene_view.objects
    click(fresh_bench.scene_tab.remove_obj)
    assert name not in e.spite.objects and name not in e.layout.names


def test_clicking_a_tree_node_shows_its_arrangement(fresh_bench: Workbench) -> None:
    e = fresh_bench.editor
    for _ in range(4):
        click(fresh_bench.solver_tab.step_btn)
    node = next(n for n in reversed(fresh_bench.tree_view.nodes) if n.moved is not None)
    fresh_bench.preview_node(node)
    C = e.ws.scene.object_centres()
    for name, p in zip(fresh_bench.session.solver.problem.names, node.arrangement):
        np.testing.assert_allclose(fresh_bench.scene_view.controls[name].position, C[p])
        np.testing.assert_allclose(e.spite.objects[name], C[p])
    moved = fresh_bench.session.solver.problem.names[node.moved]
    assert not np.allclose(fresh_bench.scene_view.controls[moved].position, e.layout.centres[moved])


@pytest.mark.slow
def test_compare_plots_both_algorithms(fresh_bench: Workbench) -> None:
    click(fresh_bench.solver_tab.compare_btn)
    deadline = time.monotonic() + 120.0
    while fresh_bench.solver_tab.compare_plot is None and time.monotonic() < deadline:
        time.sleep(0.1)
    assert fresh_bench.solver_tab.compare_plot is not None
    fig = fresh_bench.solver_tab.compare_plot.figure
    assert {tuple(t.x)[0] for t in fig.data} == {"LRS", "SLRS"}
    assert "solved" in fig.layout.title.text


@pytest.mark.slow
def test_loading_a_scene_rebuilds_the_views_and_bad_files_are_refused(fresh_bench: Workbench, tmp_path) -> None:
    e = fresh_bench.editor
    drop(e, "red", [e.ws.scene.object_centres()[free_spot(e, "red")]])
    fresh_bench.roadmap_tab.toggles[VALID].value = True
    fresh_bench.scene_tab.bundled.value = "shelf_3x6"
    click(fresh_bench.scene_tab.load)
    scene = e.ws.scene
    assert e.layout.placement_of == dict(zip(scene.object_names, scene.start))  # the file's problem again
    assert len(fresh_bench.roadmap_view.edges.points) == fresh_bench.roadmap_view.segment_count  # toggles kept
    before, shown = e.ws, set(fresh_bench.scene_view.objects)
    for name, content in [("bad.toml", b'name = "bad"\n[grid]\nrows = 0\n'), ("bin.toml", b"\xff\xfe\x00"),
                          ("abs.toml", SCENES_DIR.joinpath("shelf_3x6.toml").read_bytes().replace(
                              b"package://", b"file:///etc/")),
                          ("nested.toml", b"a = " + b"[" * 400 + b"]" * 400)]:
        upload(fresh_bench, name, content)  # refused with a notification, nothing replaced
        assert e.ws is before and set(fresh_bench.scene_view.objects) == shown
        assert name in fresh_bench.messages[-1][1] and "\n" not in fresh_bench.messages[-1][1]
    upload(fresh_bench, "mine.toml", e.scene_file()[1])  # an upload that is fine loads
    assert e.ws.scene.name == before.scene.name and e.ws is not before
    with pytest.raises(Exception, match="not a bundled scene"):  # the dropdown cannot name a path
        bundled_scene("/etc/passwd")


def test_a_load_that_fails_half_way_keeps_the_scene_as_edited_in_every_tab(fresh_bench: Workbench,
                                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    e = fresh_bench.editor
    drop(e, "red", [e.ws.scene.object_centres()[free_spot(e, "red")]])
    before_ws, before = e.ws, dict(e.layout.placement_of)
    nodes = set(fresh_bench.server.scene._handle_from_node_name)

    def broken(ws: Workspace, spite: Spite) -> None:
        raise RuntimeError("the new scene's views failed")

    monkeypatch.setattr(e, "use", broken)  # fails after the old views were torn down for the new scene
    with pytest.raises(RuntimeError):
        fresh_bench.load(load_scene("shelf_3x6"))
    assert e.ws is before_ws and e.layout.placement_of == before  # the edited problem, not the file's
    assert set(fresh_bench.server.scene._handle_from_node_name) == nodes  # every node is there again for every tab
    for n in e.layout.names:
        np.testing.assert_allclose(fresh_bench.scene_view.controls[n].position, e.layout.centres[n])
    assert set(e.spite.objects) == set(e.layout.names)


def test_line_colours_are_sent_so_they_render_as_the_legend_says() -> None:
    from slrs_app.views.colors import line_rgb, shown_unlit
    from slrs_app.views.roadmap import LABEL_COLORS

    # Pixels measured in headless Chromium (viser 1.1.1) for 20 px line segments sent with these colours.
    for sent, pixel in [((225, 125, 0), (227, 197, 59)), ((128, 0, 127), (202, 0, 194)), ((255, 0, 0), (250, 16, 20)),
                        ((32, 0, 223), (103, 0, 222))]:
        assert np.abs(np.subtract(shown_unlit(sent), pixel)).max() <= 1, (sent, shown_unlit(sent), pixel)
    for rgb in LABEL_COLORS.values():  # reachable colours come back (almost) exactly
        assert np.abs(np.subtract(shown_unlit(line_rgb(rgb)), rgb)).max() <= 2, rgb


def _random_tree(n: int, seed: int) -> list:
    from slrs.rearrange.events import TreeNode
    from slrs.rearrange.solver import OPEN

    rng = np.random.default_rng(seed)
    depth = [0]
    nodes = [TreeNode(0, None, (0,), None, None, None, 0, OPEN, 0.0)]
    for i in range(1, n):
        parent = int(rng.integers(0, i)) if rng.random() < 0.5 else i - 1  # bushy and deep at once
        depth.append(depth[parent] + 1)
        nodes.append(TreeNode(i, parent, (0,), None, None, None, depth[-1], OPEN, 0.0))
    return nodes


@pytest.mark.parametrize("n", [7, 60, 200])
def test_tree_nodes_stay_apart_and_inside_the_trees_area_beside_the_shelf(fresh_bench: Workbench, n: int) -> None:
    from slrs_app.views.camera import shelf_bounds

    tree = fresh_bench.tree_view
    nodes = _random_tree(n, seed=n)
    tree.set_nodes(nodes)
    pos, r = tree.positions, tree.radius
    assert r >= tree.min_radius
    # Inside the area: between the origin and `width` along `across`, at most `height` below the top.
    along = (pos - tree.origin) @ tree.across
    assert along.min() >= -1e-9 and along.max() <= tree.width + 1e-9
    assert pos[:, 2].max() <= tree.origin[2] + 1e-9 and pos[:, 2].min() >= tree.origin[2] - tree.height - 1e-9
    # Beside the shelf, not in it: no node inside the shelf's bounds.
    lo, hi = shelf_bounds(fresh_bench.editor.ws)
    assert not np.any(np.all((pos >= lo) & (pos <= hi), axis=1))
    # No two spheres overlap when the leaves fit at the smallest radius (the generated trees' do).
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2) + np.eye(n) * 1e9
    leaves = n - len({t.parent for t in nodes if t.parent is not None})
    if tree.height / max(leaves - 1, 1) >= 2.4 * tree.min_radius:
        assert d.min() >= 2 * r - 1e-9, (d.min(), r)
    # Each node sits at its parent's right, one level further along.
    i = np.array([t.parent for t in nodes[1:]])
    assert np.all(along[1:] > along[i])


def test_a_ray_through_a_drawn_edge_picks_it_draws_its_swept_boxes_and_names_its_blocker(
        fresh_bench: Workbench) -> None:
    from slrs.drawing import blocked_edges

    tab, rv = fresh_bench.roadmap_tab, fresh_bench.roadmap_view
    fresh_bench.editor.select("red")
    assert tab.only_blocked is not None and tab.sweep_md is not None
    tab.only_blocked.value = True  # only red's edges are drawn (and pickable)
    try:
        red = set(blocked_edges(fresh_bench.editor.spite, "red"))
        rows = rv.drawn_rows()
        assert len(rows) and set(rv.owner[rows]) <= red
        target = rows[len(rows) // 2]
        mid = rv.points[target].mean(axis=0)
        eye = mid + np.array([-1.0, 0.6, 1.0])  # from the front-left and above, as the camera looks
        edge = fresh_bench.pick_edge(eye, mid - eye)
        assert edge is not None and edge in red and fresh_bench.inspected == [edge]
        segs = rv.points[rv.owner == edge]
        from slrs_app.model.picking import ray_segment_distances

        d, t = ray_segment_distances(eye, mid - eye, segs)
        assert (d / t).min() <= 0.012  # the picked edge passes within the pick angle of the ray
        assert "red" in tab.sweep_md.content and f"edge {edge} is UNKNOWN" in tab.sweep_md.content
        assert fresh_bench.sweep_view.sweeps and fresh_bench.sweep_view.sweeps[0].hit.any()
        assert fresh_bench.server.scene.get_handle_by_name("/sweep/hit") is not None
        assert fresh_bench.pick_edge(eye, eye - mid) is None  # looking away picks nothing
    finally:
        tab.only_blocked.value = False
        fresh_bench.clear_inspection()


def _last_pose_message(bench: Workbench, name: str) -> object:
    """The newest SetPositionMessage of object `name` in the buffer that viser replays to every tab."""
    buf = bench.server._websock_server.get_message_buffer()
    with buf.buffer_lock:
        msgs = [m for m in buf.message_from_id.values()
                if type(m).__name__ == "SetPositionMessage" and m.name == f"/objects/{name}"]
    return msgs[-1]


def test_a_drop_racing_a_drag_update_of_another_tab_still_reaches_the_dragging_tab(fresh_bench: Workbench,
                                                                                  monkeypatch) -> None:
    """viser lets a drag update's broadcast (which skips the dragging tab) replace the drop's pose for every tab;
    once the drags stop, the workbench sends every pose again, to every tab."""
    monkeypatch.setattr(fresh_bench.server, "get_clients", lambda: {7: object()})  # a tab is connected: client 7
    e = fresh_bench.editor
    target = e.ws.scene.object_centres()[free_spot(e, "red")]
    calls = fresh_bench.settle.calls
    drop(e, "red", [target])
    h = fresh_bench.scene_view.controls["red"]
    np.testing.assert_allclose(h.position, target)
    # The race, as viser's update handler and our drop interleave: the dragging tab (client 7) sent an update,
    # the drop's pose was written meanwhile, and the update's broadcast then went out with the drop's pose.
    h._impl_aux.sync_cb(7, h)
    raced = _last_pose_message(fresh_bench, "red")
    assert raced.excluded_self_client == 7  # so tab 7 would keep showing its own drag pose
    assert fresh_bench.settle.wait_idle(10.0) and fresh_bench.settle.calls > calls  # the drop poked the settle
    fresh_bench.settle.poke()  # the race happened after the drop's settle was due: the next edit's settle repairs it
    assert fresh_bench.settle.wait_idle(10.0)
    fixed = _last_pose_message(fresh_bench, "red")
    assert fixed.excluded_self_client is None
    np.testing.assert_allclose(fixed.position, target)
