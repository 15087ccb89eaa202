"""Timing limits and rest points: the scene's robot.max_acceleration, URDF acceleration limits, the CLI cap,
stops at the pre-grasps, and stops added where a timed motion fails its check."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from slrs.model.scene import load_scene
from slrs.model.scene_spec import DEFAULT_MAX_ACCELERATION, RobotSpec, SceneError
from slrs.rearrange.timing import _stops_near, arm_limits, stops, time_piece, timed_trajectory, urdf_limits


def _scene_file(tmp_path: Path, value: str) -> Path:
    path = tmp_path / "accel.toml"
    path.write_text(f'name = "accel"\n[robot]\nmax_acceleration = {value}\n')
    return path


@pytest.mark.parametrize("value", ["-1.0", "0.0", "nan", "inf", "-inf", "true", '"fast"'])
def test_a_bad_max_acceleration_is_one_line_naming_file_field_and_value(tmp_path: Path, value: str) -> None:
    with pytest.raises(SceneError) as e:
        load_scene(_scene_file(tmp_path, value))
    msg = str(e.value)
    assert "\n" not in msg
    assert "accel.toml" in msg and "field robot.max_acceleration" in msg
    assert value.strip('"').replace("true", "True").lstrip("-") in msg.replace("'", "")


def test_max_acceleration_parses_defaults_and_leaves_the_build_digest_alone(tmp_path: Path) -> None:
    assert load_scene(_scene_file(tmp_path, "2.5")).spec.robot.max_acceleration == 2.5
    assert load_scene(_scene_file(tmp_path, "3")).spec.robot.max_acceleration == 3.0  # an integer is a number
    default = load_scene()
    assert default.spec.robot.max_acceleration == DEFAULT_MAX_ACCELERATION == 5.0
    # Unset (or at its default) it is not part of what the roadmap's cache key hashes; set, it is kept on save.
    assert "max_acceleration" not in default.spec.model_dump()["robot"]
    assert RobotSpec(max_acceleration=2.0).model_dump()["max_acceleration"] == 2.0
    # Set, it still leaves the roadmap's cache key alone: it only times trajectories.
    assert load_scene(_scene_file(tmp_path, "2.5")).geometry_digest() == load_scene(
        _scene_file(tmp_path, "5.0")).geometry_digest()


URDF = """<robot name="r">
  <link name="a"/><link name="b"/><link name="c"/><link name="d"/>
  <joint name="j1" type="revolute"><parent link="a"/><child link="b"/>
    <limit lower="-1" upper="1" velocity="2.0" acceleration="4.0"/></joint>
  <joint name="j2" type="revolute"><parent link="b"/><child link="c"/>
    <limit lower="-1" upper="1" velocity="3.0"/></joint>
  <joint name="j3" type="revolute"><parent link="c"/><child link="d"/>
    <limit lower="-1" upper="1" velocity="1.5" acceleration="12.0"/></joint>
</robot>"""


def _fake_ws(tmp_path: Path, scene_accel: float) -> SimpleNamespace:
    urdf = tmp_path / "r.urdf"
    urdf.write_text(URDF)
    robot = SimpleNamespace(urdf_path=urdf, joint_names=["j1", "j2", "j3"])
    scene = SimpleNamespace(spec=SimpleNamespace(robot=SimpleNamespace(max_acceleration=scene_accel)))
    return SimpleNamespace(robot=robot, scene=scene)


def test_acceleration_limits_come_from_the_urdf_else_the_scene_and_the_option_caps_them(tmp_path: Path) -> None:
    ws = _fake_ws(tmp_path, 7.0)
    np.testing.assert_array_equal(urdf_limits(ws.robot.urdf_path, ws.robot.joint_names, "acceleration"),
                                  [4.0, np.inf, 12.0])
    v, a = arm_limits(ws)  # type: ignore[arg-type]
    np.testing.assert_array_equal(v, [2.0, 3.0, 1.5])
    np.testing.assert_array_equal(a, [4.0, 7.0, 12.0])  # the scene's value only where the URDF gives none
    v, a = arm_limits(ws, joint_speed=1.8, acceleration=6.0)  # type: ignore[arg-type]
    np.testing.assert_array_equal(v, [1.8, 1.8, 1.5])
    np.testing.assert_array_equal(a, [4.0, 6.0, 6.0])  # the option replaces the scene's and caps the URDF's


def test_a_motion_stops_at_its_pre_grasps_even_where_the_path_hardly_turns() -> None:
    # grasp -> pre-grasp (straight out), a long run turning only 0.01 rad there, then in to the place grasp.
    out = np.array([[0.0, 0.0], [0.0, 0.2]])
    run = np.array([[0.0, 0.2], [0.002, 1.2]])
    into = np.array([[0.002, 1.2], [0.3, 1.2]])
    from slrs.rearrange.motion import dense_path

    path = dense_path(np.vstack([out, run[1:], into[1:]]), 0.05)
    k_pre, k_place_pre = 4, len(path) - 1 - 6
    assert stops(path, 0.1) == [0, k_place_pre, len(path) - 1]  # the 0.01 rad turn is blended
    assert stops(path, 0.1, "transfer") == [0, k_pre, k_place_pre, len(path) - 1]
    assert stops(path, 0.1, "transit") == [0, k_place_pre, len(path) - 1]


def test_stops_are_added_only_near_where_a_timed_motion_fails() -> None:
    from slrs.rearrange.motion import dense_path

    corners = np.array([[0.0, 0.0], [1.0, 0.05], [2.0, 0.0], [3.0, 0.05], [4.0, 0.0]])
    path = dense_path(corners, 0.05)
    near = _stops_near(path, path[[5]] + 1e-3)  # close to the start: only the start's corner and the first bend
    assert near <= {0, 20} and 0 in near
    far = _stops_near(path, corners[[3]])
    assert far == {60}
    data = {"robot": {"joint_names": ["a", "b"]},
            "actions": [{"object": 0, "motions": [{"kind": "retreat", "held": None, "path": path.tolist()}]}]}
    v, a = np.array([1.0, 1.0]), np.array([2.0, 2.0])
    plain = timed_trajectory(data, v, a, stop_turn=1.0)
    stopped = timed_trajectory(data, v, a, stop_turn=1.0, extra_stops=[far])
    assert stopped["duration"] > plain["duration"]
    Q = np.array([p["positions"] for p in stopped["points"]])
    V = np.array([p["velocities"] for p in stopped["points"]])
    at = int(np.argmin(np.linalg.norm(Q - corners[3], axis=1)))
    np.testing.assert_allclose(Q[at], corners[3], atol=1e-9)
    np.testing.assert_allclose(V[at], 0.0, atol=1e-9)  # at rest on the corner


def test_a_piece_meets_its_limits_at_every_sample_through_tight_bends() -> None:
    """Grid points at every waypoint: a bend made of short chords (as corner cutting leaves) is timed within
    the limits without slowing the whole piece down."""
    from slrs.rearrange.motion import dense_path

    t = np.linspace(0.0, np.pi / 2, 40)
    bend = np.stack([np.sin(t), 1 - np.cos(t)], axis=1) * 0.05
    path = dense_path(np.vstack([[[-1.0, 0.0]], bend, [[0.05, 1.0]]]), 0.05)
    vmax, amax = np.array([1.0, 1.0]), np.array([3.0, 3.0])
    piece = time_piece(path, vmax, amax, dt=0.002)
    assert np.all(np.abs(piece.v) <= vmax * (1 + 1e-6)) and np.all(np.abs(piece.a) <= amax * (1 + 1e-6))
    fd = np.diff(piece.q, axis=0) / np.diff(piece.t)[:, None]
    assert np.all(np.abs(fd) <= vmax * (1 + 1e-6))
    assert piece.t[-1] < 4.0  # two 1 rad runs at up to 1 rad/s: not crawling
