"""Grasp rules stated and checked: yaws measured on the surface an object stands on (or in the world when the
scene says so), objects wider than the gripper opens refused when the scene is read, and a reason for every
placement and shape that has no grasp (the build's error, its warning and `slrs build --explain`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from slrs.core.errors import SlrsError
from slrs.geometry.shapes import Box, Cylinder
from slrs.grasping.explain import APPROACH, HITS, Miss, describe
from slrs.grasping.grasps import approach_yaws, compute_grasps, explain_grasps, grip_width, home_config
from slrs.model.scene import SceneError, load_scene, narrowest_width, scene_from_dict
from slrs.validity.collision import CollisionChecker
from slrs.workspace import motion_checker, robot_for

UR5 = {"home": [0.0, -2.2, 2.4, -0.2, 1.5708, 0.0],
       "sample_lower": [-2.0, -3.1416, -3.1416, -3.1416, -3.1416, -1.5708],
       "sample_upper": [2.0, 0.0, 3.1416, 3.1416, 3.1416, 1.5708]}


def _scene(tmp: Path, name: str, **tables) -> Path:
    d = {"name": name, "robot": dict(UR5), "grid": {"rows": 1, "cols": 2}, "objects": {"names": ["a"]},
         "planner": {"grasp_yaws_deg": [0.0], "ik_seeds": 16}}
    for k, v in tables.items():
        d[k] = {**d.get(k, {}), **v} if isinstance(v, dict) else v
    path = tmp / f"{name}.toml"
    path.write_text(tomli_w.dumps(d))
    return path


def _explain(path: Path) -> tuple[list[dict], object, CollisionChecker]:
    sc = load_scene(path)
    robot = robot_for(sc)
    checker = CollisionChecker(robot, sc.statics, sc.shapes[0], home=home_config(sc, robot))
    return explain_grasps(sc, robot, checker, motion_checker(sc, checker)), sc, checker


def test_grasp_yaws_are_measured_on_the_surface_unless_the_scene_says_world() -> None:
    turned = scene_from_dict({"name": "t", "shelf": {"front_xyz": [0.0, 0.4, 0.25], "yaw_deg": 90.0},
                              "planner": {"grasp_yaws_deg": [-15.0, 0.0, 15.0]}})
    p = turned.placements[0]
    assert np.allclose(np.rad2deg(approach_yaws(turned, p)), [75.0, 90.0, 105.0])  # into the turned shelf
    world = scene_from_dict({"name": "w", "shelf": {"front_xyz": [0.0, 0.4, 0.25], "yaw_deg": 90.0},
                             "planner": {"grasp_yaws_deg": [-15.0, 0.0, 15.0], "grasp_yaws_frame": "world"}})
    assert np.allclose(np.rad2deg(approach_yaws(world, world.placements[0])), [-15.0, 0.0, 15.0])
    # The bundled shelves face +x: their surface frame is the world's, so their grasps are what they were.
    plain = scene_from_dict({"name": "p"})
    assert all(np.allclose(approach_yaws(plain, q), np.deg2rad([-30, -15, 0, 15, 30])) for q in plain.placements)


def test_a_turned_shelf_keeps_its_grasps(tmp_path: Path) -> None:
    """The shelf and the arm's base joint turned a quarter round together: every placement still has its grasp."""
    home = [1.5708] + UR5["home"][1:]
    path = _scene(tmp_path, "turned", shelf={"front_xyz": [0.0, 0.40, 0.25], "yaw_deg": 90.0},
                  robot={"home": home, "sample_lower": [-0.5] + UR5["sample_lower"][1:],
                         "sample_upper": [3.6] + UR5["sample_upper"][1:]})
    report, _, _ = _explain(path)
    assert [(r["placement"], r["grasps"], r["yaws_deg"]) for r in report] == [("r0c0", 1, [0.0]), ("r0c1", 1, [0.0])]


def test_objects_wider_than_the_gripper_opens_are_refused_when_the_scene_is_read() -> None:
    assert narrowest_width(Cylinder(0.03, 0.1)) == pytest.approx(0.06)
    assert narrowest_width(Box((0.08, 0.05, 0.1), 0.3)) == pytest.approx(0.05)
    assert grip_width(Box((0.08, 0.05, 0.1)), 0.0, np.pi / 2) == pytest.approx(0.08)
    with pytest.raises(SceneError) as e:
        scene_from_dict({"name": "w", "objects": {"names": ["soda", "pen"], "shapes": ["soda", "default"]},
                         "shapes": {"soda": {"type": "cylinder", "radius": 0.03, "height": 0.12}}})
    msg = str(e.value)
    assert msg == ("<scene>: field shapes.soda: object 'soda' (cylinder radius=0.03, height=0.12) is 60.0 mm wide "
                   "at its narrowest, wider than the gripper opens (55.0 mm, robot.finger_opening), so it cannot "
                   "be grasped"), msg
    # A gripper that opens wider takes it.
    scene_from_dict({"name": "w", "robot": {"finger_opening": 0.07}, "objects": {"names": ["soda"],
                     "shapes": ["soda"]}, "shapes": {"soda": {"type": "cylinder", "radius": 0.03, "height": 0.12}}})


@pytest.mark.slow
def test_placements_without_grasps_say_why(tmp_path: Path) -> None:
    far = _scene(tmp_path, "far", shelf={"front_xyz": [1.40, 0.0, 0.25]})
    report, sc, checker = _explain(far)
    assert [r["why_none"] for r in report] == ["no IK solution within reach (yaw 0)"] * 2
    robot = robot_for(sc)
    with pytest.raises(SlrsError) as e:
        compute_grasps(sc, robot, checker)
    assert str(e.value) == ("scene 'far': no placement can be grasped: r0c0 (default): no IK solution within reach "
                            "(yaw 0); r0c1 (default): no IK solution within reach (yaw 0) (`slrs build --explain` "
                            "reports every placement)")
    # A lip along the shelf's front edge: the arm hits it, and the report names the link and the obstacle.
    lip = _scene(tmp_path, "lip", shelf={}, obstacles=[{"name": "lip", "type": "box", "size": [0.02, 0.7, 0.08],
                                                        "frame": "shelf", "xyz": [0.01, 0.0, 0.04]}])
    report, sc, checker = _explain(lip)
    assert all(r["grasps"] == 0 and "hits 'lip'" in r["why_none"] and "link '" in r["why_none"] for r in report)
    # The approach's reason names the nearest pair along it (here the same configuration at both ends).
    q = np.asarray(UR5["home"])
    assert describe(Miss(0, 0, 0.0, HITS, q=q), sc, checker).startswith("at the grasp, link '")
    assert describe(Miss(0, 0, 0.0, APPROACH, q=q, pre_q=q), sc, checker).startswith(
        "the pre-grasp approach is blocked: link '")


@pytest.mark.slow
def test_build_explain_prints_every_placement(tmp_path: Path, capsys) -> None:
    from slrs.cli import main

    far = _scene(tmp_path, "far", shelf={"front_xyz": [1.40, 0.0, 0.25]})
    assert main(["build", str(far), "--explain", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scene"] == "far" and [r["placement"] for r in out["placements"]] == ["r0c0", "r0c1"]
    assert main(["build", str(far), "--explain"]) == 0
    text = capsys.readouterr().out
    assert "r0c0: no grasp: no IK solution within reach (yaw 0)" in text
