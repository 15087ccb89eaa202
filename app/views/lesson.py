"""What a lesson's stop draws besides the workbench's own views: the camera it asks for, a halo around the object
it is about, and (in a recording, where the panel is not part of the page) its caption above the shelf.

The named cameras are solved from the workspace like the initial view (slrs_app.views.camera), so they frame
any shelf beside the panel: `overview` is the initial view, `shelf` the shelf nearer (from its left, so the arm
does not stand in the way), `above` a top view of the shelf as in the paper's Fig. 2 (seen a little from the
front), `tree` the search tree with the shelf beside it.
"""

from __future__ import annotations

import numpy as np
import trimesh
import viser
from slrs_app.views.camera import camera_pose, shelf_bounds, tree_frame

from slrs import Workspace

HALO_COLOR = (230, 0, 160)  # magenta, as the mark where the compared searches part
HALO_RADIUS = 0.045  # m around the object's axis
CAPTION_SCALE = 1.0
CAPTION_WIDTH = 90  # characters per caption line in a recording


# In the frame of camera.CAMERA_DIRECTION (towards the robot's base, to its left, up), so they suit any scene.
SHELF_DIRECTION = (0.55, 1.0, 0.95)  # the shelf nearer, from its left and above, past the arm rather than through it
ABOVE_DIRECTION = (0.45, 0.0, 1.0)  # nearly straight down, the robot's side at the bottom of the screen
TREE_MARGIN = 0.05  # m around the tree's area


def named_camera(ws: Workspace, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) of a named lesson camera on this workspace, framed as the initial view is (beside
    the panel, at both window sizes)."""
    if name == "overview":
        return camera_pose(ws)
    lo, hi = shelf_bounds(ws)
    corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
    if name == "shelf":
        return camera_pose(ws, corners, SHELF_DIRECTION)
    if name == "above":
        return camera_pose(ws, corners, ABOVE_DIRECTION)
    tree = tree_frame(ws)
    top_left, across = tree["origin"], tree["across"] * (tree["width"] + TREE_MARGIN)
    down = np.array([0.0, 0.0, tree["height"] + TREE_MARGIN])
    area = np.vstack([top_left, top_left + across, top_left - down, top_left + across - down])
    return camera_pose(ws, np.vstack([area, corners]))


def wrap(text: str, width: int = CAPTION_WIDTH) -> str:
    """A caption broken into lines of at most `width` characters (between words)."""
    lines: list[str] = []
    for word in text.split():
        if lines and len(lines[-1]) + 1 + len(word) <= width:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return "\n".join(lines)


class LessonView:
    """The lesson's own drawing on `server`: the halo, the camera and, with `captions`, the caption label."""

    def __init__(self, server: viser.ViserServer, ws: Workspace, captions: bool = False) -> None:
        self.server = server
        self.ws = ws
        self._halo: viser.MeshHandle | None = None
        self._caption: viser.LabelHandle | None = None
        if captions:
            lo, hi = shelf_bounds(ws)
            self._caption = server.scene.add_label("/lesson/caption", "", position=(hi[0], hi[1], hi[2] + 0.12),
                                                   font_screen_scale=CAPTION_SCALE, anchor="bottom-left")
        ring = trimesh.creation.torus(HALO_RADIUS, 0.004, major_sections=40, minor_sections=6)
        self._ring = (np.asarray(ring.vertices, np.float32), np.asarray(ring.faces, np.uint32))

    def set_caption(self, text: str) -> None:
        if self._caption is not None:
            self._caption.text = wrap(text)

    def halo(self, obj: str | None) -> None:
        """Ring object `obj` (it follows the object: the ring hangs below its drawn node); None: no ring."""
        if self._halo is not None:
            try:
                self._halo.remove()
            except Exception:  # the object (and its ring with it) was removed with a new problem
                pass
            self._halo = None
        if obj is not None:
            V, F = self._ring
            self._halo = self.server.scene.add_mesh_simple(f"/objects/{obj}/lesson_halo", V, F, color=HALO_COLOR,
                                                           cast_shadow=False, receive_shadow=False)

    def point_camera(self, camera: str | dict[str, list[float]],
                     clients: list[viser.ClientHandle] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Move the cameras of `clients` (default every tab) and the initial one, which new tabs and recordings
        take, to the stop's view."""
        if isinstance(camera, str):
            position, look_at = named_camera(self.ws, camera)
        else:
            position, look_at = np.asarray(camera["position"], float), np.asarray(camera["look_at"], float)
        cam = self.server.initial_camera
        cam.position, cam.look_at = position, look_at
        for client in self.server.get_clients().values() if clients is None else clients:
            client.camera.position = position  # first: viser moves the look-at point along with the position
            client.camera.look_at = look_at
        return position, look_at
