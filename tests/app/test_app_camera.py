"""The workbench's first view is computed from the scene: it looks at the placements from the robot's side,
framing the arm, the placements and the search tree beside the panel at both window sizes, whichever way
the shelf faces (checked by projecting in numpy, as the browser test checks it in Chromium)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from slrs_app.views.camera import (
    CAMERA_FOV_DEG,
    FRAME_PANEL_PX,
    FRAMED_VIEWPORTS,
    camera_pose,
    framed_points,
    robot_side,
    scene_bounds,
)

from slrs.grasping.grasps import home_config
from slrs.model.scene import scene_from_dict
from slrs.workspace import robot_for

UR5 = {"home": [0.0, -2.2, 2.4, -0.2, 1.5708, 0.0]}


def _ws(scene):
    """What the camera reads of a workspace (scene, robot, home), without building a roadmap."""
    robot = robot_for(scene)
    return SimpleNamespace(scene=scene, robot=robot, home=home_config(scene, robot))


def _project(points: np.ndarray, position: np.ndarray, look_at: np.ndarray, w: int, h: int) -> np.ndarray:
    """Pixel coordinates (n, 2) of points seen by a camera at `position` looking at `look_at`, z up."""
    fwd = (look_at - position) / np.linalg.norm(look_at - position)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    rel = points - position
    depth = rel @ fwd
    assert np.all(depth > 0)
    t = np.tan(np.deg2rad(CAMERA_FOV_DEG) / 2)
    x = (rel @ right) / depth / (t * w / h)
    y = (rel @ up) / depth / t
    return np.stack([(x + 1) * w / 2, (1 - y) * h / 2], axis=1)


@pytest.mark.parametrize("yaw", [0.0, 90.0, -135.0])
def test_the_first_view_looks_at_the_placements_from_the_robots_side(yaw: float) -> None:
    a = np.deg2rad(yaw)
    front = [0.45 * np.cos(a), 0.45 * np.sin(a), 0.25]
    home = [UR5["home"][0] + a] + UR5["home"][1:]
    scene = scene_from_dict({"name": "turned", "robot": {"home": home}, "shelf": {"front_xyz": front, "yaw_deg": yaw},
                             "grid": {"rows": 2, "cols": 4}})
    ws = _ws(scene)
    towards = robot_side(scene)
    assert np.allclose(towards, [-np.cos(a), -np.sin(a), 0.0], atol=1e-9)
    position, look_at = camera_pose(ws)
    centre = np.mean([p.base for p in scene.placements], axis=0)
    seen_from = (position - centre) / np.linalg.norm(position - centre)
    # From the robot's side, a little to its left, and from above: the same view of the shelf at every turn.
    left = np.array([towards[1], -towards[0], 0.0])
    expect = np.array([1.0, 0.6, 1.0]) / np.linalg.norm([1.0, 0.6, 1.0])
    assert np.allclose([seen_from @ towards, seen_from @ left, seen_from[2]], expect, atol=0.15)
    for w, h in FRAMED_VIEWPORTS:
        xy = _project(framed_points(ws), position, look_at, w, h)
        assert xy[:, 0].min() > 0 and xy[:, 0].max() < w - FRAME_PANEL_PX + 20, (w, xy[:, 0].min(), xy[:, 0].max())
        assert xy[:, 1].min() > 0 and xy[:, 1].max() < h, (h, xy[:, 1].min(), xy[:, 1].max())
    if yaw % 90.0:
        return  # the framed bounds are axis-aligned, so a shelf turned obliquely is framed from a little further
    # Turned a quarter with the scene, the camera turns with it: the same distance from what it looks at.
    plain = scene_from_dict({"name": "plain", "robot": UR5, "shelf": {"front_xyz": [0.45, 0.0, 0.25]},
                             "grid": {"rows": 2, "cols": 4}})
    p0, l0 = camera_pose(_ws(plain))
    assert np.linalg.norm(position - look_at) == pytest.approx(np.linalg.norm(p0 - l0), rel=0.02)


def test_a_scene_without_a_shelf_is_framed_by_its_placements_supports() -> None:
    scene = scene_from_dict({"name": "table", "obstacles": [
        {"name": "table", "type": "box", "size": [0.4, 0.8, 0.2], "xyz": [0.55, 0.0, 0.1]},
        {"name": "far_wall", "type": "box", "size": [0.1, 8.0, 3.0], "xyz": [4.0, 0.0, 1.5]}],
        "placements": [{"name": f"p{i}", "on": "table", "xy": [0.0, 0.1 * i - 0.15]} for i in range(4)]})
    lo, hi = scene_bounds(scene)
    assert np.allclose(lo, [0.35, -0.4, 0.0]) and hi[0] == pytest.approx(0.75) and hi[2] > 0.2  # not the wall
    position, look_at = camera_pose(_ws(scene))
    assert position[0] < look_at[0]  # from the robot's side (-x)
