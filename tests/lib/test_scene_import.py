"""Scenes users bring: a MoveIt planning scene as the static obstacles, objects of mixed shapes, plans that
replay clean in check_plan and in an independent fcl replay, and version-1 plan files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from slrs.geometry.shapes import Box, Cylinder, Mesh, Sphere
from slrs.model.moveit import load_planning_scene
from slrs.model.plan_format import parse_plan
from slrs.model.scene import SceneError, load_scene
from slrs.rearrange.events import Solved
from slrs.rearrange.plan_file import plan_to_dict
from slrs.rearrange.problem import problem_from_scene
from slrs.rearrange.solver import Solver
from slrs.validity.plan_check import check_plan
from tests.independent import plan_replay
from tests.scenes import planning_scene, small_scene


def test_moveit_collision_objects_map_to_obstacles(tmp_path: Path) -> None:
    sc = load_scene(small_scene(tmp_path))
    by = {o.name: o for o in sc.obstacles}
    assert sorted(by) == ["backdrop/0", "backdrop/1", "bottle", "rock"]
    bottle = by["bottle"]
    assert bottle.shape == Cylinder(0.02, 0.16)  # CYLINDER dimensions are [height, radius]
    assert np.allclose(bottle.pose[:3, 3], [0.72, -0.25, 0.33])  # object pose @ primitive pose
    assert by["backdrop/0"].shape == Box((0.02, 0.9, 0.6)) and isinstance(by["backdrop/1"].shape, Sphere)
    rock = by["rock"]
    assert isinstance(rock.shape, Mesh) and len(rock.shape.faces) == 4
    assert np.allclose(rock.pose[:3, :3], np.diag([-1.0, -1.0, 1.0]))
    # A frame offset in the scene file moves everything.
    moved = load_planning_scene(tmp_path / "lab.scene.yaml", "x", np.array(
        [[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], float))
    assert np.allclose(moved[0].pose[:3, 3], [0.82, -0.25, 0.33])


@pytest.mark.parametrize("kind, name", [(4, "cone"), ("torus", "'torus'")])
def test_unknown_primitive_types_are_errors_naming_the_object(tmp_path: Path, kind, name: str) -> None:
    ps = planning_scene()
    ps["world"]["collision_objects"][1]["primitives"][1]["type"] = kind
    path = tmp_path / "bad.scene.yaml"
    path.write_text(yaml.safe_dump(ps))
    with pytest.raises(SceneError, match=rf"bad\.scene\.yaml: object 'backdrop' .*primitives\.1\.type: "
                                         rf"primitive type {name} is not supported") as e:
        load_planning_scene(path, "s.toml: field moveit.file")
    assert "\n" not in str(e.value)
    path.write_text("world: {collision_objects: [ {id: x, primitives: [}")
    with pytest.raises(SceneError, match=r"bad\.scene\.yaml: not valid YAML at line 1"):
        load_planning_scene(path, "s.toml: field moveit.file")


def test_planning_scenes_that_repeat_parts_through_aliases_are_refused(tmp_path: Path) -> None:
    """YAML aliases can repeat a list of parts without making the file larger: the part count is capped."""
    prims = ", ".join(["{type: 1, dimensions: [0.1, 0.1, 0.1]}"] * 100)
    poses = ", ".join(["{position: {x: 0.0}}"] * 100)
    objects = "".join(f"  - {{id: o{i}, primitives: *p, primitive_poses: *q}}\n" for i in range(60))
    path = tmp_path / "alias.yaml"
    path.write_text(f"p: &p [{prims}]\nq: &q [{poses}]\nworld:\n collision_objects:\n{objects}")
    with pytest.raises(SceneError, match=r"object 'o50' .*more than 5000 primitives and meshes"):
        load_planning_scene(path, "s.toml: field moveit.file")


@pytest.fixture(scope="module")
def small_ws(tmp_path_factory):
    from slrs.workspace import load_workspace

    return load_workspace(load_scene(small_scene(tmp_path_factory.mktemp("moveit"))))


def crate_in_the_way(data: dict) -> dict:
    """The plan cut to its first move of another object, from the arrangement just before it, with the crate
    standing where that move puts its object: a plan whose only fault is the crate in the way."""
    bad = json.loads(json.dumps(data))
    poses = {o["name"]: o["start_pose"] for o in bad["objects"]}
    for a in bad["actions"]:
        if a["object"] != "crate":
            break
        poses["crate"] = a["to_pose"]
    for o in bad["objects"]:
        o["start_pose"] = o["goal_pose"] = poses[o["name"]]
    next(o for o in bad["objects"] if o["name"] == a["object"])["goal_pose"] = a["to_pose"]
    next(o for o in bad["objects"] if o["name"] == "crate")["start_pose"] = a["to_pose"]
    next(o for o in bad["objects"] if o["name"] == "crate")["goal_pose"] = a["to_pose"]
    bad["actions"] = [a]
    return bad


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["lrs", "slrs"])
def test_mixed_objects_among_moveit_obstacles_plan_and_replay_clean_independently(small_ws, algorithm) -> None:
    ws = small_ws
    summary = ws.summary()
    assert summary["connected"] and summary["placements_grasped"] == 6
    problem = problem_from_scene(ws)
    assert [ws.scene.shapes[s].type for s in problem.shapes] == ["cylinder", "cylinder", "box"]
    spite = None
    if algorithm == "slrs":
        from slrs.spite.labels import Spite

        spite = Spite.build(ws)
    end = Solver(ws, problem, algorithm, math.inf, seed=0, spite=spite, max_expansions=120,
                 strategy="random").run()  # (needs 35)
    assert isinstance(end, Solved), end
    data = json.loads(json.dumps(plan_to_dict(ws, end.plan, end.stats)))
    assert data["version"] == 3 and {o["shape"]["type"] for o in data["objects"]} == {"cylinder", "box"}
    assert {b["shape"]["type"] for b in data["static_obstacles"]} == {"cylinder", "sphere", "mesh"}
    moved = {a["object"] for a in data["actions"]}
    assert moved == {"tall", "short", "crate"}
    assert check_plan(parse_plan(data)) == []
    assert plan_replay(data) == []
    # The replay sees each object's own shape: the crate standing in the tall cylinder's way collides.
    bad = crate_in_the_way(data)
    assert any("is not free" in e for e in check_plan(parse_plan(bad)))
    assert plan_replay(bad, first=True)


def test_version_1_plan_files_still_load_and_replay(ws) -> None:
    """A plan written by the version-1 code (two identical cylinders on the default scene)."""
    data = json.loads((Path(__file__).resolve().parents[1] / "data" / "plan_v1.json").read_text())
    data["robot"]["urdf"] = str(ws.robot.urdf_path)  # the file names the URDF on the machine that wrote it
    plan = parse_plan(data)
    assert plan.version == 1 and plan.held is not None
    assert check_plan(plan) == []
    assert plan_replay(data) == []
    # Each object's own size counts (version 1 files could not say so; check_plan now reads every object's).
    data["objects"][1]["radius"] = 0.07
    assert any("is not free" in e for e in check_plan(parse_plan(data)))
    assert plan_replay(data, first=True)
