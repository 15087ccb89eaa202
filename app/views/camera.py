"""Where the camera starts and where the search tree stands, so arm, placements and tree share the initial view.

The view is solved for, not tuned: from the robot's side of the placements (a direction computed from the
scene: from the placements towards the robot's base, turned a little to the robot's left, and from above),
the nearest camera that fits the shelf or the placements' supports, the arm and the tree beside the panel
at both window sizes the project checks (1280x720 and 1440x900). Plain numpy except `frame_view`, which
points a server's initial camera.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from slrs import Scene, Workspace
from slrs.drawing import obb_world

# From the placements towards the camera, in the frame of the robot's side: towards the robot's base, to its left
# (as the robot faces the placements), above. For the bundled shelves (robot at the origin, shelf along +x)
# that is the world's (-1, 0.6, 1): the front-left view of the paper's Fig. 4.
CAMERA_DIRECTION = (1.0, 0.6, 1.0)
CAMERA_FOV_DEG = 50.0  # vertical, as viser's camera takes it
FRAMED_VIEWPORTS = ((1280, 720), (1440, 900))  # window sizes (px) the initial view is made to fit
FRAME_PANEL_PX = 400  # the control panel's share of the canvas' right edge, with its margin
FRAME_MARGIN_PX = 16  # kept free around what the view frames
TREE_WIDTH = 0.42  # metres the tree's levels spread over (left to right)
TREE_HEIGHT = 1.05  # metres its leaves spread over (top to bottom)
TREE_GAP = 0.04  # between the shelf and the tree, on screen
TREE_ABOVE = 0.15  # the root's height above the shelf's top
TREE_LABEL = 0.10  # metres the labels beside the tree's rightmost nodes reach further right


def shelf_bounds(ws: Workspace) -> np.ndarray:
    """The bounds (2, 3) of what the objects stand in: min and max corners over the shelf's boards and walls, or,
    in a scene without a generated shelf, over the boxes the placements stand on and every object shape standing
    on every placement."""
    return scene_bounds(ws.scene)


def scene_bounds(scene: Scene) -> np.ndarray:
    """`shelf_bounds` of a scene."""
    if scene.shelf_boxes:
        boxes = [b.aabb() for b in scene.shelf_boxes]
    else:
        supports = set(scene.support_names())
        boxes = [o.aabb() for o in scene.obstacles if o.name in supports]
        boxes += [scene.placed(p.index, s).aabb() for p in scene.placements for s in range(len(scene.shapes))]
    return np.array([np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)])


def robot_side(scene: Scene) -> np.ndarray:
    """Unit horizontal vector from the placements' centre towards the robot's base (-x if the base stands right
    above or below it)."""
    centre = np.mean([p.base for p in scene.placements], axis=0)
    d = scene.base_pose[:3, 3] - centre
    d[2] = 0.0
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-9 else np.array([-1.0, 0.0, 0.0])


def view_axes(ws: Workspace, direction: tuple[float, float, float] = CAMERA_DIRECTION) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors of the initial view (or of a view from `direction`, in the same frame as CAMERA_DIRECTION):
    towards the camera from what it looks at, and the screen's right (horizontal)."""
    return scene_view_axes(ws.scene, direction)


def scene_view_axes(scene: Scene, direction: tuple[float, float, float] = CAMERA_DIRECTION
                    ) -> tuple[np.ndarray, np.ndarray]:
    """`view_axes` of a scene: `direction` (default CAMERA_DIRECTION) in the frame of the robot's side of the
    placements."""
    towards = robot_side(scene)
    left = np.array([towards[1], -towards[0], 0.0])  # the robot's left as it faces the placements
    a, b, c = direction
    back = a * towards + b * left + np.array([0.0, 0.0, c])
    back = back / np.linalg.norm(back)
    right = np.cross(-back, [0.0, 0.0, 1.0])
    return back, right / np.linalg.norm(right)


def tree_frame(ws: Workspace) -> dict[str, Any]:
    """Where the search tree stands (TreeView keyword arguments): a vertical plane facing the initial camera,
    just left of the shelf as the camera sees it (the arm comes in from the right, and the panel covers the
    canvas' right edge), from a little above the shelf's top down to below its bottom board."""
    lo, hi = shelf_bounds(ws)
    centre = (lo + hi) / 2.0
    _, right = view_axes(ws)
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
    reach = float(np.max((corners - centre) @ -right))  # the shelf's extent to the left on screen
    origin = centre - right * (reach + TREE_GAP + TREE_WIDTH)
    origin[2] = hi[2] + TREE_ABOVE
    return {"origin": origin, "across": right, "width": TREE_WIDTH, "height": TREE_HEIGHT}


def arm_corners(ws: Workspace) -> np.ndarray:
    """The corners (8 per body, 3) of the arm's collision bodies' bounding boxes at its home configuration."""
    signs = np.array(np.meshgrid([-1.0, 1.0], [-1.0, 1.0], [-1.0, 1.0])).reshape(3, -1).T
    poses = ws.robot.body_poses(ws.home)
    out = []
    for k, b in enumerate(ws.robot.bodies):
        c, R, h = obb_world(poses[:, k], b.obb_centre, b.obb_rot, b.obb_half)
        out.append(c[0] + (signs * h[0]) @ R[0].T)
    return np.vstack(out) if out else ws.robot.base_pose[None, :3, 3]


def framed_points(ws: Workspace) -> np.ndarray:
    """The points (n, 3) the initial view must show: the corners of the shelf's bounds (`shelf_bounds`), the arm
    at home and the search tree's area (its top and bottom corners, with room for the labels beside its leaves)."""
    lo, hi = shelf_bounds(ws)
    tree = tree_frame(ws)
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
    top_left, across = tree["origin"], tree["across"] * (tree["width"] + TREE_LABEL)
    down = np.array([0.0, 0.0, tree["height"]])
    return np.vstack([corners, arm_corners(ws), top_left, top_left + across,
                      top_left - down, top_left + across - down])


def _offsets(points: np.ndarray, back: np.ndarray, distance: float, axis: np.ndarray, lo: float,
             hi: float) -> tuple[float, float]:
    """For a camera `distance` behind the look-at point along `back`, the interval of look-at offsets along
    `axis` (a screen axis) that keep every point's screen coordinate (the tangent of its angle from the view
    axis) within [lo, hi]."""
    depth = distance - points @ back  # in front of the camera: the points' depth seen from it
    along = points @ axis
    return float(np.max(along - hi * depth)), float(np.min(along - lo * depth))


def camera_pose(ws: Workspace, points: np.ndarray | None = None,
                direction: tuple[float, float, float] = CAMERA_DIRECTION) -> tuple[np.ndarray, np.ndarray]:
    """Initial camera (position, look_at): from the robot's side of the placements, to its left and above (for
    the bundled shelves the front-left view of the paper's Fig. 4), as near as lets the arm, shelf and tree
    fit the part of the canvas the panel leaves free in every FRAMED_VIEWPORTS size (viser's field of view is
    vertical, so a taller window sees less to the sides), and centred in it. Wider or taller shelves are seen
    from further away. Other `points` (n, 3) seen from another `direction` make other views (a lesson's) framed
    the same way."""
    back, right = view_axes(ws, direction)
    up = np.cross(back, right)
    points = framed_points(ws) if points is None else np.asarray(points, dtype=float)
    centre = (points.min(axis=0) + points.max(axis=0)) / 2.0
    points = points - centre
    tan_v = float(np.tan(np.deg2rad(CAMERA_FOV_DEG) / 2.0))

    def fit(distance: float) -> tuple[float, float] | None:
        """The look-at offsets (right, up) that fit at `distance`, centred in the room left; None if none do."""
        us, vs = [], []
        for w, h in FRAMED_VIEWPORTS:
            tan_h = tan_v * w / h
            left, usable = -1.0 + 2.0 * FRAME_MARGIN_PX / w, 1.0 - 2.0 * (FRAME_PANEL_PX + FRAME_MARGIN_PX) / w
            us.append(_offsets(points, back, distance, right, left * tan_h, usable * tan_h))
            edge = 1.0 - 2.0 * FRAME_MARGIN_PX / h
            vs.append(_offsets(points, back, distance, up, -edge * tan_v, edge * tan_v))
        (u0, u1), (v0, v1) = [(max(a for a, _ in iv), min(b for _, b in iv)) for iv in (us, vs)]
        return None if u0 > u1 or v0 > v1 else ((u0 + u1) / 2.0, (v0 + v1) / 2.0)

    near, far = 0.1, 1.0
    while fit(far) is None:
        near, far = far, far * 2.0
    for _ in range(40):  # bisect to the nearest distance that fits
        mid = (near + far) / 2.0
        near, far = (near, mid) if fit(mid) is not None else (mid, far)
    offsets = fit(far)
    assert offsets is not None  # `far` always fits
    u, v = offsets
    look_at = centre + right * u + up * v
    return look_at + back * far, look_at


def frame_view(server: viser.ViserServer, ws: Workspace) -> None:
    """Point the initial camera at this workspace. viser moves tabs whose camera nobody has touched yet,
    including tabs opened while the workspace loaded; tabs whose view was moved keep it."""
    position, look_at = camera_pose(ws)
    cam = server.initial_camera
    cam.position, cam.look_at, cam.fov = position, look_at, float(np.deg2rad(CAMERA_FOV_DEG))


COMPARE_SHARE = 0.42  # of the tree's height each of the two compared trees gets (the rest: gap and titles)
COMPARE_INSET = 0.04  # metres the compared trees stand nearer the shelf (the upper one is nearer the camera,
# so its root would otherwise stand left of the tree area the view frames)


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
