"""Scene files: the bundled scenes load, and every bad field is named with its value."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from slrs.model.scene import (
    SCENES_DIR,
    SceneError,
    load_scene,
    scene_from_dict,
    scene_to_toml,
)


def _default() -> dict:
    return tomllib.loads((SCENES_DIR / "shelf_3x6.toml").read_text())


def _raw_toml(data: dict) -> str:
    import json

    lines = []
    for k, v in data.items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {json.dumps(v)}")
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{k}]")
            lines += [f"{kk} = {json.dumps(vv)}" for kk, vv in v.items()]
    return "\n".join(lines)


def test_default_scene_is_the_papers_setup() -> None:
    sc = load_scene()
    assert sc.name == "shelf_3x6"
    assert len(sc.placements) == 16 and {p.name for p in sc.excluded} == {"r2c0", "r2c5"}
    assert len(sc.object_names) == 3 and len(sc.start) == 3 and len(sc.goal) == 3
    # Every placement stands on the board top, inside the side and back walls.
    board = next(b for b in sc.shelf_boxes if b.name == "board")
    top = board.aabb()[1, 2]
    for p in sc.placements:
        assert p.base[2] == pytest.approx(top)
    inner = [b.aabb() for b in sc.shelf_boxes if b.name.startswith("wall")]
    centres = sc.object_centres()
    for bb in inner:
        lo, hi = bb
        inside = np.all((centres + sc.cylinder.radius > lo) & (centres - sc.cylinder.radius < hi), axis=1)
        assert not inside.any()


@pytest.mark.parametrize("name", ["shelf_3x6", "shelf_dense", "shelf_two_levels", "shelf_4x8", "shelf_3x6_paper"])
def test_bundled_scenes_load(name: str) -> None:
    sc = load_scene(name)
    assert sc.start is not None and len(sc.start) == len(sc.object_names)


def test_toml_round_trip() -> None:
    sc = load_scene()
    again = scene_from_dict(tomllib.loads(scene_to_toml(sc.spec)))
    assert again.spec == sc.spec


@pytest.mark.parametrize(
    "change, pattern",
    [
        (lambda d: d["shelf"].update(bogus=1), r"bad\.toml: unknown field 'shelf\.bogus'"),
        (lambda d: d["grid"].update(rows="three"), r"bad\.toml: field grid\.rows: .*'three'"),
        (lambda d: d["objects"].update(start=["r0c1", "r0c1", "r2c2"]), r"field objects\.start: objects overlap"),
        (lambda d: d["objects"].update(goal=["r0c1", "r9c9", "r2c2"]), r"field objects\.goal: 'r9c9' is not a usable"),
        (lambda d: d["objects"].update(radius=0.06), r"field objects\.radius: 0\.06 makes objects .* overlap"),
        (lambda d: d["grid"].update(rows=5), r"field grid: row 3 at depth 0\.380 m lies outside the shelf"),
        (lambda d: d["grid"].update(cols=8), r"field grid: column 0 at -0\.350 m lies outside the shelf"),
        (lambda d: d["robot"].update(urdf="missing/arm.urdf"), r"field robot\.urdf: file not found.*missing/arm\.urdf"),
        (lambda d: d["objects"].update(height=0.5), r"field objects\.height: 0\.5 does not fit"),
        (lambda d: d["grid"].update(excluded=["r7c0"]), r"field grid\.excluded: 'r7c0' is not a placement"),
    ],
)
def test_bad_fields_are_named(tmp_path: Path, change, pattern: str) -> None:
    data = _default()
    change(data)
    path = tmp_path / "bad.toml"
    path.write_text(_raw_toml(data))
    with pytest.raises(SceneError, match=pattern):
        load_scene(path)


def test_a_branch_off_the_chain_is_held_and_the_scene_can_set_it(tmp_path: Path) -> None:
    from slrs.model.robot import RobotError
    from slrs.workspace import robot_for

    urdf = tmp_path / "branchy.urdf"
    link = '<link name="{0}"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>'
    joint = ('<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
             '<axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>')
    urdf.write_text("<robot name='b'>" + "".join(link.format(n) for n in ("base", "tool0", "x"))
                    + joint.format("j1", "base", "tool0") + joint.format("jx", "base", "x") + "</robot>")
    data = _default()
    data["robot"]["urdf"] = str(urdf)
    for fld in ("home", "sample_lower", "sample_upper"):
        data["robot"].pop(fld, None)
    path = tmp_path / "s.toml"
    path.write_text(_raw_toml(data).replace("[robot]\n", "[robot]\nfixed_joints = { jx = 0.5 }\n"))
    assert robot_for(load_scene(path)).held_joints == {"jx": 0.5}
    path.write_text(_raw_toml(data).replace("[robot]\n", "[robot]\nfixed_joints = { jx = 2.0 }\n"))
    with pytest.raises(RobotError, match=r"s\.toml: field robot\.fixed_joints: .*'jx' = 2\.0 is outside its limits"):
        robot_for(load_scene(path))


def test_unknown_scene_name_lists_the_bundled_ones() -> None:
    with pytest.raises(SceneError, match="not found.*shelf_3x6"):
        load_scene("no_such_scene")


def test_invalid_toml_is_reported_with_the_file(tmp_path: Path) -> None:
    p = tmp_path / "broken.toml"
    p.write_text("name = [unclosed")
    with pytest.raises(SceneError, match="broken.toml: not valid TOML"):
        load_scene(p)


@pytest.mark.parametrize(
    "field, value, pattern",
    [
        ("home", [0.0, 1.0], r"field robot\.home: 2 values for a robot with 6 joints"),
        ("sample_lower", [0.0] * 7, r"field robot\.sample_lower: 7 values"),
        ("home", [0.0, 9.0, 0.0, 0.0, 0.0, 0.0], r"field robot\.home: outside the joint limits"),
        ("gripper_links", ["finger"], r"field robot\.gripper_links: 'finger' is not a link"),
    ],
)
def test_joint_space_fields_are_checked_against_the_robot(tmp_path: Path, field: str, value, pattern: str) -> None:
    from slrs.workspace import robot_for

    data = _default()
    data["robot"][field] = value
    path = tmp_path / "s.toml"
    path.write_text(_raw_toml(data))
    with pytest.raises(SceneError, match=pattern):
        robot_for(load_scene(path))


# -- shapes, obstacles, named placements, MoveIt import -------------------------------------------------


def _write(tmp_path: Path, data: dict, name: str = "s.toml") -> Path:
    import tomli_w

    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return path


def _two_close_placements(d: dict) -> None:
    """Only named placements (no grid), two of them 3 cm apart: cylinders of radius 2 cm overlap."""
    d.pop("grid")
    d["placements"] = [{"name": "a", "xy": [0.1, 0.0]}, {"name": "b", "xy": [0.1, 0.03]}]
    d["objects"].update(start=None, goal=None)


def test_new_bundled_scenes_use_shapes_obstacles_and_named_placements() -> None:
    mixed = load_scene("shelf_mixed")
    assert [s.type for s in mixed.shapes] == ["cylinder", "cylinder", "box"]
    assert [mixed.shapes[s].type for s in mixed.object_shapes] == ["cylinder", "cylinder", "box", "cylinder"]
    # Each object stands on the board with its own height.
    for s, sh in enumerate(mixed.shapes):
        assert mixed.object_pose(0, s)[2, 3] == pytest.approx(mixed.placements[0].base[2] + sh.height / 2)
    obst = load_scene("shelf_obstacle")
    assert {o.name for o in obst.obstacles} == {"post", "block"}
    assert all(p.row == -1 for p in obst.placements)
    turned = obst.placement("middle_left")
    assert turned.yaw == pytest.approx(np.deg2rad(15.0))
    box = obst.shape_index(next(s for s in obst.shapes if s.type == "box"))
    R = obst.object_pose(turned.index, box)[:3, :3]
    assert np.arctan2(R[1, 0], R[0, 0]) == pytest.approx(np.deg2rad(15.0))


def test_toml_round_trip_with_shapes_obstacles_and_placements() -> None:
    sc = load_scene("shelf_obstacle")
    text = scene_to_toml(sc.spec)
    assert "[[obstacles]]" in text and "[[placements]]" in text and "[shapes.crate]" in text
    assert scene_from_dict(tomllib.loads(text), sc.path).spec == sc.spec


@pytest.mark.parametrize(
    "change, pattern",
    [
        (lambda d: d.update(shapes={"big": {"type": "cone", "radius": 1}}),
         r"field shapes\.big\.type: unknown shape type 'cone'"),
        (lambda d: d.update(shapes={"ball": {"type": "sphere", "radius": 0.02}}),
         r"field shapes\.ball\.type: a sphere can only be a static"),
        (lambda d: d.update(shapes={"b": {"type": "box", "size": [0.04, 0.04]}}),
         r"field shapes\.b\.size: .*\[0\.04, 0\.04\]"),
        (lambda d: d["objects"].update(shapes=["default", "nope", "default"]),
         r"field objects\.shapes: 'nope' is not a shape"),
        (lambda d: d["objects"].update(shapes=["default"]), r"field objects\.shapes: 1 shapes for 3 objects"),
        (lambda d: d.update(shapes={"wide": {"type": "box", "size": [0.12, 0.04, 0.1]}}),
         r"field shapes\.wide: a box .* neighbouring placements overlap"),
        (lambda d: d.update(obstacles=[{"name": "post", "type": "cylinder", "radius": 0.02, "height": 0.2,
                                        "frame": "shelf", "xyz": [0.18, 0.05, 0.1]}]),
         r"field grid: an object .* on placement 'r1c3' would overlap obstacle 'post' \(exclude it"),
        (lambda d: d.update(obstacles=[{"name": "board", "type": "sphere", "radius": 0.1, "xyz": [1, 1, 1]}]),
         r"field obstacles: two static obstacles are named 'board'"),
        (lambda d: d.update(obstacles=[{"name": "m", "type": "mesh", "file": "missing.stl"}]),
         r"field obstacles\.0: mesh file not found .*missing\.stl"),
        (lambda d: d.update(placements=[{"name": "edge", "xy": [0.1, 0.34]}]),
         r"field placements\.0 \(edge\)\.xy: a cylinder .* does not fit on the shelf board"),
        (lambda d: d.update(placements=[{"name": "r0c0", "xy": [0.2, 0.1]}]), r"two placements are named 'r0c0'"),
        (lambda d: d.update(placements=[{"name": "p", "xy": [0.2, 0.1], "on": "table"}]),
         r"field placements\.0 \(p\)\.on: 'table' is neither 'shelf' nor a box obstacle"),
        (_two_close_placements,
         r"field placements: objects on placements 'a' and 'b' would overlap"),
    ],
)
def test_bad_shapes_obstacles_and_placements_are_named(tmp_path: Path, change, pattern: str) -> None:
    data = _default()
    change(data)
    for k in ("start", "goal"):
        if data["objects"].get(k) is None:
            data["objects"].pop(k, None)
    with pytest.raises(SceneError, match=pattern) as e:
        load_scene(_write(tmp_path, data, "bad.toml"))
    assert str(e.value).startswith(str(tmp_path / "bad.toml")) and "\n" not in str(e.value)


def test_named_placements_on_a_box_obstacle_and_mesh_obstacles_from_files(tmp_path: Path) -> None:
    import trimesh

    trimesh.creation.icosphere(radius=0.05).export(tmp_path / "rock.obj")
    data = _default()
    data["obstacles"] = [
        {"name": "table", "type": "box", "size": [0.3, 0.4, 0.02], "xyz": [0.5, 0.6, 0.2], "rpy": [0, 0, 0.3]},
        {"name": "rock", "type": "mesh", "file": "rock.obj", "frame": "shelf", "xyz": [0.3, 0.3, 0.05]},
    ]
    data["placements"] = [{"name": "t1", "xy": [0.05, -0.1], "on": "table", "yaw_deg": 10.0}]
    sc = load_scene(_write(tmp_path, data))
    t1 = sc.placement("t1")
    assert t1.base[2] == pytest.approx(0.21) and t1.yaw == pytest.approx(0.3 + np.deg2rad(10.0))
    assert len(sc.placements) == 17 and sc.placements[-1].name == "t1"
    rock = next(o for o in sc.obstacles if o.name == "rock")
    assert rock.aabb()[1, 2] == pytest.approx(0.25 + 0.1, abs=1e-3)


@pytest.mark.parametrize("extra, fld", [
    ('[moveit]\nfile = "/etc/hostname"\n', "moveit.file"),
    ('[[obstacles]]\nname = "m"\ntype = "mesh"\nfile = "part.stl"\n', r"obstacles\.0\.file"),
])
def test_uploaded_scenes_cannot_name_files_on_the_server(extra: str, fld: str) -> None:
    from slrs.model.scene import scene_from_bytes

    with pytest.raises(SceneError, match=rf"up\.toml: field {fld}: an uploaded scene cannot name other files"):
        scene_from_bytes(f'name = "x"\n{extra}'.encode(), "up.toml")


def test_max_perturbations_is_a_solver_limit_outside_the_build_key() -> None:
    paper = load_scene("shelf_3x6_paper")
    assert paper.planner.max_perturbations == 400 and load_scene("shelf_3x6").planner.max_perturbations == 100
    data = tomllib.loads((SCENES_DIR / "shelf_3x6_paper.toml").read_text())
    data["planner"]["max_perturbations"] = 100
    assert scene_from_dict(data).geometry_digest() == paper.geometry_digest()  # the same cached roadmap
    data["planner"]["max_perturbations"] = 0
    with pytest.raises(SceneError, match="max_perturbations"):
        scene_from_dict(data)


@pytest.mark.slow
def test_paper_scene_has_free_grasps_whose_approach_is_blocked() -> None:
    """shelf_3x6_paper's point: a grasp free of the other objects whose approach is not, more often than on
    shelf_3x6_front (the paper's Fig. 2), with every one of the 16 placements graspable."""
    from slrs.grasping.grasps import compute_grasps, home_config
    from slrs.validity.collision import CollisionChecker
    from slrs.workspace import motion_checker, robot_for

    def approach_only(name: str) -> tuple[int, int]:
        scene = load_scene(name)
        robot = robot_for(scene)
        checker = CollisionChecker(robot, scene.statics, scene.shapes[0], scene.spec.robot.gripper_links,
                                   home=home_config(scene, robot))
        g = compute_grasps(scene, robot, checker, motion=motion_checker(scene, checker))
        assert g.pick_blockers_grasp is not None and g.place_blockers_grasp is not None
        only = (g.pick_blockers & ~g.pick_blockers_grasp).sum() + (g.place_blockers & ~g.place_blockers_grasp).sum()
        return len(set(g.placement.tolist())), int(only)

    placed, paper = approach_only("shelf_3x6_paper")
    _, front = approach_only("shelf_3x6_front")
    assert placed == 16 and paper >= 20 and paper >= 3 * front
