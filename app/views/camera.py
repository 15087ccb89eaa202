"""Where the camera starts and where the search tree stands, so arm, shelf and tree share the initial view.

Tuned on 1280x720 screenshots (benchmarks/workbench.py --screenshot). Plain
numpy except `frame_view`, which points a server's initial camera.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from slrs import Workspace

CAMERA_DIRECTION = (-1.0, 0.6, 1.0)  # from the scene towards the camera: front (-x), left (+y), above
CAMERA_DISTANCE = 1.45  # for a scene of CAMERA_FRAMED's size; scaled for others
CAMERA_FOV_DEG = 50.0
CAMERA_PAN = 0.30  # metres the view is panned right, so the scene clears the panel on the right of the canvas
CAMERA_FRAMED = (1.29, 0.72)  # the width and height (m) that CAMERA_DISTANCE frames (those of shelf_3x6's view)
TREE_WIDTH = 0.42  # metres the tree's levels spread over (left to right)
TREE_HEIGHT = 1.05  # metres its leaves spread over (top to bottom)
TREE_GAP = 0.04  # between the shelf and the tree, on screen
TREE_ABOVE = 0.15  # the root's height above the shelf's top


def shelf_bounds(ws: Workspace) -> np.ndarray:
    """The shelf's axis-aligned bounds (2, 3): min and max corners over its boards and walls."""
    return np.array([np.min([b.aabb()[0] for b in ws.scene.shelf_boxes], axis=0),
                     np.max([b.aabb()[1] for b in ws.scene.shelf_boxes], axis=0)])


def view_axes() -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of the initial view: towards the camera from what it looks at, and the screen's right
    (horizontal)."""
    back = np.asarray(CAMERA_DIRECTION, dtype=float)
    back = back / np.linalg.norm(back)
    right = np.cross(-back, [0.0, 0.0, 1.0])
    return back, right / np.linalg.norm(right)


def tree_frame(ws: Workspace) -> dict[str, Any]:
    """Where the search tree stands (TreeView keyword arguments): a vertical plane facing the initial camera,
    just left of the shelf as the camera sees it (the arm comes in from the right, and the panel covers the
    canvas' right edge), from a little above the shelf's top down to below its bottom board."""
    lo, hi = shelf_bounds(ws)
    centre = (lo + hi) / 2.0
    _, right = view_axes()
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
    reach = float(np.max((corners - centre) @ -right))  # the shelf's extent to the left on screen
    origin = centre - right * (reach + TREE_GAP + TREE_WIDTH)
    origin[2] = hi[2] + TREE_ABOVE
    return {"origin": origin, "across": right, "width": TREE_WIDTH, "height": TREE_HEIGHT}


def camera_pose(ws: Workspace) -> tuple[np.ndarray, np.ndarray]:
    """Initial camera (position, look_at): from the front-left and above the shelf (as in the paper's Fig. 4),
    at the middle of the arm, shelf and tree, panned so they sit in the part of the canvas the panel leaves free.
    The distance grows with the scene (wider or taller shelves) so everything stays in view."""
    lo, hi = shelf_bounds(ws)
    tree = tree_frame(ws)
    back, right = view_axes()
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
    points = np.vstack([corners, ws.robot.base_pose[:3, 3], tree["origin"], tree["origin"] + right * TREE_WIDTH])
    target = (points.min(axis=0) + points.max(axis=0)) / 2.0
    target[2] = (points[:, 2].min() + hi[2]) / 2.0  # from the robot's base to the shelf's top
    scale = max(np.ptp(points @ right) / CAMERA_FRAMED[0], np.ptp(points[:, 2]) / CAMERA_FRAMED[1])
    look_at = target + right * CAMERA_PAN * scale
    return look_at + back * CAMERA_DISTANCE * scale, look_at


def frame_view(server: viser.ViserServer, ws: Workspace) -> None:
    """Point the initial camera at this workspace. viser moves tabs whose camera nobody has touched yet,
    including tabs opened while the workspace loaded; tabs whose view was moved keep it."""
    position, look_at = camera_pose(ws)
    cam = server.initial_camera
    cam.position, cam.look_at, cam.fov = position, look_at, float(np.deg2rad(CAMERA_FOV_DEG))


COMPARE_SHARE = 0.42  # of the tree's height each of the two compared trees gets (the rest: gap and titles)
COMPARE_INSET = 0.04  # metres the compared trees stand nearer the shelf (the upper one is nearer the camera and
# would lose its root off the canvas' left edge at 1440x900)


def compare_frames(ws: Workspace) -> list[dict[str, Any]]:
    """Where the LRS and the sLRS tree stand when compared (TreeView keyword arguments): the search tree's area
    split in two, LRS above, sLRS below, each with room above it for its title."""
    base = tree_frame(ws)
    h = base["height"]
    base = dict(base, origin=base["origin"] + base["across"] * COMPARE_INSET, width=base["width"] - COMPARE_INSET)
    top = dict(base, height=h * COMPARE_SHARE)
    drop = np.array([0.0, 0.0, h * (1.0 - COMPARE_SHARE)])
    below = dict(base, height=h * COMPARE_SHARE, origin=base["origin"] - drop)
    return [top, below]
