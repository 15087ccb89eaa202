"""MoveIt planning scenes as whole scenes: both YAML forms of a pose, collision objects made the movable
objects (their shapes, their start placements, placements on imported boxes), no generated shelf, and a
one-line error for every malformed input."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w
import yaml

from slrs.geometry.shapes import Cylinder
from slrs.model.moveit import load_planning_scene
from slrs.model.scene import SceneError, load_scene, scene_from_dict
from tests.scenes import planning_scene

ROOT = Path(__file__).resolve().parents[2]


def _as_lists(ps: dict) -> dict:
    """The same planning scene with every pose written as lists (position [x, y, z], orientation [x, y, z, w])."""
    out = copy.deepcopy(ps)

    def conv(p: dict) -> dict:
        pos, rot = p.get("position", {}), p.get("orientation", {})
        return {"position": [pos.get(c, 0.0) for c in "xyz"], "orientation": [rot.get(c, 0.0) for c in "xyzw"]}

    for obj in out["world"]["collision_objects"]:
        if "pose" in obj:
            obj["pose"] = conv(obj["pose"])
        for key in ("primitive_poses", "mesh_poses"):
            if key in obj:
                obj[key] = [conv(p) for p in obj[key]]
    return out


def test_list_poses_load_as_mapping_poses(tmp_path: Path) -> None:
    (tmp_path / "maps.yaml").write_text(yaml.safe_dump(planning_scene()))
    (tmp_path / "lists.yaml").write_text(yaml.safe_dump(_as_lists(planning_scene())))
    maps = load_planning_scene(tmp_path / "maps.yaml", "s.toml: field moveit.file")
    lists = load_planning_scene(tmp_path / "lists.yaml", "s.toml: field moveit.file")
    assert [o.name for o in maps] == [o.name for o in lists]
    for a, b in zip(maps, lists):
        assert np.allclose(a.pose, b.pose)
    assert np.allclose(lists[-1].pose[:3, :3], np.diag([-1.0, -1.0, 1.0]))  # the quaternion's order is x y z w


@pytest.mark.parametrize("pose, field, says", [
    ({"position": [0.1, 0.2]}, "pose.position", "a list of 2 numbers, expected 3"),
    ({"position": [0.1, 0.2, "up"]}, "pose.position.z", "not a finite number (value 'up')"),
    ({"position": [0, 0, 0], "orientation": [0, 0, 1]}, "pose.orientation", "a list of 3 numbers, expected 4"),
    ({"position": {"x": 0.1, "q": 2}}, "pose.position.q", "not one of x, y, z"),
    ({"position": 0.3}, "pose.position", "expected a mapping of x, y, z or a list [x, y, z]"),
    ({"position": [0, 0, 0], "rotation": [0, 0, 0, 1]}, "pose.rotation", "a pose has only position and orientation"),
    ([0.1, 0.2, 0.3], "pose", "not a pose"),
])
def test_malformed_poses_are_one_line_errors_naming_file_field_and_value(tmp_path: Path, pose, field: str,
                                                                         says: str) -> None:
    ps = planning_scene()
    ps["world"]["collision_objects"][0]["pose"] = pose
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(ps))
    with pytest.raises(SceneError) as e:
        load_planning_scene(path, "s.toml: field moveit.file")
    msg = str(e.value)
    assert "\n" not in msg and "bad.yaml: object 'bottle'" in msg and f"field {field}" in msg and says in msg, msg


def _table_scene(tmp: Path, objects: list[str] | None = None, extra: dict | None = None,
                 cans: list[dict] | None = None) -> dict:
    """A table (a box) with two cans and a sphere on it, as a planning scene; the scene file as a dict."""
    def pose(xyz):
        return {"position": list(xyz), "orientation": [0.0, 0.0, 0.0, 1.0]}

    cans = cans if cans is not None else [
        {"id": "can_a", "pose": pose([0.50, 0.10, 0.2505]), "primitives": [{"type": 3, "dimensions": [0.10, 0.02]}],
         "primitive_poses": [pose([0, 0, 0])]},
        {"id": "can_b", "pose": pose([0.50, -0.10, 0.2405]), "primitives": [{"type": 3, "dimensions": [0.08, 0.02]}],
         "primitive_poses": [pose([0, 0, 0])]},
    ]
    ps = {"world": {"collision_objects": [
        {"id": "table", "pose": pose([0.55, 0.0, 0.10]), "primitives": [{"type": 1, "dimensions": [0.4, 0.8, 0.2]}],
         "primitive_poses": [pose([0, 0, 0])]},
        *cans,
        {"id": "ball", "pose": pose([0.65, 0.3, 0.25]), "primitives": [{"type": 2, "dimensions": [0.05]}],
         "primitive_poses": [pose([0, 0, 0])]},
    ]}}
    (tmp / "table.yaml").write_text(yaml.safe_dump(ps))
    d = {"name": "table", "moveit": {"file": "table.yaml", **({"objects": objects} if objects is not None else {})},
         "placements": [{"name": "spare", "on": "table", "xy": [-0.05, 0.0]}]}
    d.update(extra or {})
    return d


def _load(tmp: Path, d: dict):
    path = tmp / "table.toml"
    path.write_text(tomli_w.dumps(d))
    return load_scene(path)


def test_moveit_objects_become_the_movable_objects(tmp_path: Path) -> None:
    sc = _load(tmp_path, _table_scene(tmp_path, ["can_*"]))
    assert sc.object_names == ["can_a", "can_b"]
    assert sc.shapes == [Cylinder(0.02, 0.10), Cylinder(0.02, 0.08)] and sc.object_shapes == [0, 1]
    assert [o.name for o in sc.obstacles] == ["table", "ball"]  # everything else stays static
    assert sc.shelf_boxes == []  # obstacles and no [shelf]: no generated shelf
    assert sc.placement_names() == ["can_a", "can_b", "spare"]
    assert sc.start == [0, 1]  # where the planning scene has them
    a = sc.placement("can_a")
    assert a.support == "table" and np.allclose(a.base, [0.50, 0.10, 0.20])  # set down on the table's top
    assert sc.support_names() == ["table"]
    # Ids work as well as patterns, and objects.start may move them.
    d = _table_scene(tmp_path, ["can_b", "can_a"])
    d["objects"] = {"start": ["spare", "can_a"]}
    sc = _load(tmp_path, d)
    assert sc.object_names == ["can_a", "can_b"] and sc.start == [2, 0]  # in the planning scene's order


def test_a_scene_without_shelf_has_one_only_without_obstacles(tmp_path: Path) -> None:
    plain = scene_from_dict({"name": "plain"})
    assert [b.name for b in plain.shelf_boxes][:1] == ["board"] and len(plain.placements) == 16 + 2
    static = _load(tmp_path, _table_scene(tmp_path, extra={"objects": {"names": ["one"]}}))
    assert static.shelf_boxes == [] and "can_a" in [o.name for o in static.obstacles]
    shelf = _load(tmp_path, _table_scene(tmp_path, ["can_*"], {"shelf": {"front_xyz": [0.4, 0.0, 0.6]}}))
    assert {b.name for b in shelf.shelf_boxes} >= {"board", "top"}


@pytest.mark.parametrize("objects, extra, cans, field, says", [
    (["jar_*"], None, None, "field moveit.objects.0", "'jar_*' matches no collision object of the planning scene"),
    (["ball"], None, None, "object 'ball'", "a sphere cannot be a movable object"),
    (["can_*"], {"objects": {"names": ["x", "y"]}}, None, "field objects.names",
     "the objects are the planning scene's moveit.objects"),
    (["can_*"], {"grid": {"rows": 1}}, None, "field grid", "refers to the shelf, but the scene has none"),
    (["can_*"], None, [{"id": "can_a", "pose": {"position": [0.5, 0.1, 0.30]},
                        "primitives": [{"type": 3, "dimensions": [0.1, 0.02]}],
                        "primitive_poses": [{"position": [0, 0, 0]}]}],
     "object 'can_a'", "no level box top lies within 10 mm of its bottom at (0.5, 0.1, 0.25)"),
    (["can_*"], None, [{"id": "can_a", "pose": {"position": [0.5, 0.1, 0.25], "orientation": [0.7071, 0, 0, 0.7071]},
                        "primitives": [{"type": 3, "dimensions": [0.1, 0.02]}],
                        "primitive_poses": [{"position": [0, 0, 0]}]}],
     "object 'can_a'", "must stand upright (its z axis is 90.0 degrees from vertical)"),
    (["can_*"], None, [{"id": "can_a", "primitives": [{"type": 3, "dimensions": [0.1, 0.02]}] * 2,
                        "primitive_poses": [{"position": [0.5, 0.1, 0.25]}] * 2}],
     "object 'can_a'", "must be one box or cylinder primitive (it has 2 parts)"),
    (["can*"], None, [{"id": "can a", "pose": {"position": [0.5, 0.1, 0.25]},
                       "primitives": [{"type": 3, "dimensions": [0.1, 0.02]}],
                       "primitive_poses": [{"position": [0, 0, 0]}]}],
     "field id", "'can a' cannot name a movable object"),
])
def test_malformed_moveit_objects_are_one_line_errors(tmp_path: Path, objects, extra, cans, field: str,
                                                      says: str) -> None:
    with pytest.raises(SceneError) as e:
        _load(tmp_path, _table_scene(tmp_path, objects, extra, cans))
    msg = str(e.value)
    assert "\n" not in msg and "table." in msg and field in msg and says in msg, msg


def test_bundled_bookshelf_reads_its_cans_from_the_list_form_yaml() -> None:
    sc = load_scene(ROOT / "scenes" / "bookshelf_cans.toml")
    assert sc.object_names == ["can_0", "can_1", "can_2", "can_3"] and sc.shelf_boxes == []
    assert "vase" in [o.name for o in sc.obstacles] and not any(o.name.startswith("can") for o in sc.obstacles)
    assert len(sc.placements) == 10 and sc.support_names() == ["bookshelf/0", "bookshelf/1"]
    assert all(abs(np.rad2deg(p.surface_yaw) - 10.0) < 1e-4 for p in sc.placements)  # the bookshelf's turn


@pytest.mark.slow
def test_the_bookshelf_builds_from_its_yaml_and_its_cans_are_rearranged_with_clean_plans(tmp_path: Path) -> None:
    """The bundled bookshelf, read from the planning-scene YAML as it is: random problems of its four cans solve
    (bounded by expansions) and every plan passes check_plan."""
    import math

    from slrs.model.plan_format import parse_plan
    from slrs.rearrange.events import Solved
    from slrs.rearrange.plan_file import plan_to_dict
    from slrs.rearrange.problem import random_problem
    from slrs.rearrange.solver import Solver
    from slrs.validity.plan_check import check_plan
    from slrs.workspace import load_workspace

    ws = load_workspace(load_scene(ROOT / "scenes" / "bookshelf_cans.toml"))
    s = ws.summary()
    assert s["connected"] and s["placements_grasped"] == 10
    for seed in range(3):
        problem = random_problem(ws, 4, seed)
        assert list(problem.names) == ws.scene.object_names
        end = Solver(ws, problem, "lrs", math.inf, seed=0, max_expansions=200).run()
        assert isinstance(end, Solved), (seed, end)
        plan = json.loads(json.dumps(plan_to_dict(ws, end.plan, end.stats)))
        assert {o["name"] for o in plan["objects"]} == {"can_0", "can_1", "can_2", "can_3"}
        statics = [b["name"] for b in plan.get("static_boxes", []) + plan.get("static_obstacles", [])]
        assert "vase" in statics and not any(n.startswith("can") for n in statics)
        assert check_plan(parse_plan(plan)) == [], seed
