"""The tool frame convention: which tool axes approach and close, and where the grasp point is."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from slrs.geometry.transforms import translation
from slrs.grasping.grasps import grasp_point_offset, held_object
from slrs.model.scene import SCENES_DIR, Scene, SceneError, load_scene
from slrs.model.scene_spec import RobotSpec

BASE = (SCENES_DIR / "shelf_3x6.toml").read_text()


def test_the_default_convention_is_the_tool_frame_moved_along_z() -> None:
    spec = RobotSpec()
    assert spec.approach_axis == "z" and spec.closing_axis == "x" and spec.finger_opening == 0.055
    np.testing.assert_array_equal(grasp_point_offset(spec), translation([0.0, 0.0, spec.grasp_offset]))


@pytest.mark.parametrize("approach, closing", [("-z", "y"), ("x", "-y"), ("y", "z")])
def test_other_axes_put_the_grasp_frame_on_them(approach: str, closing: str) -> None:
    spec = RobotSpec(approach_axis=approach, closing_axis=closing, grasp_offset=0.1)
    G = grasp_point_offset(spec)
    a, c = spec.tool_axes()
    np.testing.assert_array_equal(G[:3, 2], a)  # the grasp frame's z is the approach
    np.testing.assert_array_equal(G[:3, 0], c)  # its x the closing direction
    np.testing.assert_allclose(G[:3, :3] @ G[:3, :3].T, np.eye(3))
    assert np.linalg.det(G[:3, :3]) == pytest.approx(1.0)  # a rotation, not a mirror
    np.testing.assert_array_equal(G[:3, 3], 0.1 * a)


def _scene(tmp_path: Path, extra: str) -> Scene:
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace("grasp_offset = 0.04\n", f"grasp_offset = 0.04\n{extra}\n"))
    return load_scene(path)


def test_a_held_object_sits_at_the_grasp_point_whatever_the_axes(tmp_path: Path) -> None:
    plain, turned = _scene(tmp_path, ""), _scene(tmp_path, 'approach_axis = "-y"\nclosing_axis = "z"')
    a, b = held_object(plain).tool_T_object, held_object(turned).tool_T_object
    # The same object pose seen from a tool frame whose axes are renamed: one fixed rotation apart.
    R = grasp_point_offset(turned.spec.robot)[:3, :3]
    np.testing.assert_allclose(b[:3, :3], R @ a[:3, :3], atol=1e-12)
    np.testing.assert_allclose(b[:3, 3], R @ a[:3, 3], atol=1e-12)


def test_parallel_axes_are_refused_naming_the_field(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"s\.toml.*robot.*approach_axis '-x' and closing_axis 'x'"):
        _scene(tmp_path, 'approach_axis = "-x"')
    with pytest.raises(SceneError, match=r"robot\.closing_axis"):
        _scene(tmp_path, 'closing_axis = "w"')
    assert tomllib.loads(BASE)["robot"]["grasp_offset"] == 0.04
