"""The workbench on objects of several shapes among static obstacles: the rules use each object's own shape,
SPITE is told each one's shape, and the view draws each shape's mesh and the obstacles.

The scene is tests.scenes' small one: a tall cylinder, a short cylinder and a box on a 2 x 3 grid, with
obstacles from a MoveIt planning scene (a bottle standing on the board among them).
"""

from __future__ import annotations

import numpy as np
import pytest
from slrs_app.model.editor import Editor
from slrs_app.workbench import Workbench

from slrs.workspace import Workspace
from tests.app.editing import drop


@pytest.fixture(scope="module")
def ws(small_ws: Workspace) -> Workspace:
    """This module's workspace is the small mixed-shape scene's (the shared `spite`, `editor`, `fresh_bench` follow)."""
    return small_ws


def test_objects_keep_their_shapes_in_the_layout_and_in_spite(editor: Editor) -> None:
    sc = editor.ws.scene
    assert [sc.shapes[editor.layout.shape_of(n)].type for n in editor.layout.names] == ["cylinder", "cylinder", "box"]
    for n, placed in editor.spite.placed.items():
        assert placed.shape == sc.shapes[editor.layout.shape_of(n)]
        assert np.allclose(placed.pose[:3, 3], editor.layout.centres[n])
    # Each stands on the board with its own height.
    bottoms = {n: editor.spite.placed[n].aabb()[0, 2] for n in editor.layout.names}
    assert np.allclose(list(bottoms.values()), sc.placements[0].base[2])


def test_overlap_and_obstacle_rules_use_each_objects_own_shape(editor: Editor) -> None:
    short, tall = "short", "tall"
    c = editor.layout.centres[tall]
    z = editor.layout.centres[short][2]
    # Radii 0.015 + 0.02 = 0.035: 0.034 apart overlaps; 0.036 does not (two tall ones, 0.04, would).
    editor.free_placement = True
    drop(editor, short, [np.array([c[0] + 0.034, c[1], z])])
    assert editor.listener.refusals and "overlap tall" in editor.listener.refusals[-1][1]
    ok = np.array([c[0] + 0.036, c[1], z])
    drop(editor, short, [ok])
    np.testing.assert_allclose(editor.layout.centres[short], ok)
    # The bottle from the planning scene stands on the board: nothing can be put into it.
    bottle = next(o for o in editor.ws.scene.obstacles if o.name == "bottle")
    n = len(editor.listener.refusals)
    drop(editor, "crate", [np.array([bottle.pose[0, 3], bottle.pose[1, 3], editor.layout.centres["crate"][2]])])
    assert len(editor.listener.refusals) == n + 1 and "inside the bottle" in editor.listener.refusals[-1][1]


def test_added_objects_have_the_chosen_shape_and_are_saved_with_it(editor: Editor) -> None:
    sc = editor.ws.scene
    box = sc.shape_names.index("crate")
    name = editor.add_object(box)
    assert editor.spite.placed[name].shape.type == "box"
    spec = editor.scene_spec()
    assert spec.objects.shapes[spec.objects.names.index(name)] == "crate"


def test_the_view_draws_each_shape_and_the_obstacles(fresh_bench: Workbench) -> None:
    sc = fresh_bench.editor.ws.scene
    for n in fresh_bench.editor.layout.names:
        shape = sc.shapes[fresh_bench.editor.layout.shape_of(n)]
        V = np.asarray(fresh_bench.scene_view.objects[n].vertices)
        np.testing.assert_allclose(V.max(axis=0) - V.min(axis=0), 2 * shape.local_box()[2], atol=1e-6)
    nodes = {name for name in fresh_bench.server.scene._handle_from_node_name}
    assert {f"/obstacles/{o.name}" for o in sc.obstacles} <= nodes
