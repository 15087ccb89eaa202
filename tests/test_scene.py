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


@pytest.mark.parametrize("name", ["shelf_3x6", "shelf_dense", "shelf_two_levels", "shelf_4x8"])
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


def test_not_a_serial_arm_is_reported_when_the_robot_loads(tmp_path: Path) -> None:
    from slrs.model.robot import RobotError
    from slrs.roadmap.workspace import robot_for

    urdf = tmp_path / "branchy.urdf"
    link = '<link name="{0}"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>'
    joint = ('<joint name="{0}" type="revolute"><parent link="{1}"/><child link="{2}"/>'
             '<axis xyz="0 0 1"/><limit lower="-1" upper="1"/></joint>')
    urdf.write_text("<robot name='b'>" + "".join(link.format(n) for n in ("base", "tool0", "x"))
                    + joint.format("j1", "base", "tool0") + joint.format("jx", "base", "x") + "</robot>")
    data = _default()
    data["robot"]["urdf"] = str(urdf)
    path = tmp_path / "s.toml"
    path.write_text(_raw_toml(data))
    with pytest.raises(RobotError, match="not a serial arm.*'jx'"):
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
    from slrs.roadmap.workspace import robot_for

    data = _default()
    data["robot"][field] = value
    path = tmp_path / "s.toml"
    path.write_text(_raw_toml(data))
    with pytest.raises(SceneError, match=pattern):
        robot_for(load_scene(path))
