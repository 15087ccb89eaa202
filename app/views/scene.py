"""The physical scene in viser: shelf, robot, cylinders with goal ghosts, and placement markers.

Everything here is server-scoped, so every browser tab sees the same scene.
The view only draws; deciding where an object may stand is the model's job
(slrs_app.model.rules). The objects' shape is drawn in `set_objects` and the
markers' size in `_draw_markers`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import viser
import yourdfpy
from slrs_app.views.colors import instance_rgb
from viser.extras import ViserUrdf

from slrs import Workspace, matrix_to_wxyz, resolve_uri

SHELF_COLOR = (196, 170, 130)
MARKER_COLOR = (150, 150, 160)
ROBOT_COLOR = (0.68, 0.71, 0.76)
MARKER_GOAL_COLOR = (250, 250, 250)


def _load_urdf(path: Path, collision: bool) -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(path), filename_handler=lambda fname: str(resolve_uri(fname, path.parent)),
                              load_meshes=not collision, build_scene_graph=not collision,
                              load_collision_meshes=collision, build_collision_scene_graph=collision)


def _bind(on_drag: Callable[[str, viser.TransformControlsEvent], None],
          name: str) -> Callable[[viser.TransformControlsEvent], None]:
    """The gizmo callback of object `name`."""
    return lambda event: on_drag(name, event)


def _disc(radius: float, segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A flat disc (vertices, faces) in the xy plane, for the placement markers."""
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    rim = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)], axis=1)
    verts = np.vstack([[0.0, 0.0, 0.0], rim]).astype(np.float32)
    i = np.arange(segments)
    faces = np.stack([np.zeros_like(i), 1 + i, 1 + (i + 1) % segments], axis=1).astype(np.uint32)
    return verts, faces


class SceneView:
    """Server-scoped nodes of the physical scene; `objects` and `ghosts` are keyed by object name."""

    def __init__(self, server: viser.ViserServer, ws: Workspace,
                 on_marker_click: Callable[[viser.SceneNodePointerEvent], None] | None = None) -> None:
        self.server = server
        self.ws = ws
        self.objects: dict[str, viser.CylinderHandle] = {}
        self.ghosts: dict[str, viser.CylinderHandle] = {}
        self.controls: dict[str, viser.TransformControlsHandle] = {}
        self._draw_shelf()
        self._draw_markers()
        if on_marker_click is not None:
            self.markers.on_click(on_marker_click)
        self._draw_robot()

    # -- static parts -------------------------------------------------------------------------
    def _draw_shelf(self) -> None:
        for box in self.ws.scene.shelf_boxes:
            # The top board is see-through so the camera can look into the shelf (as in the paper's Fig. 2).
            opacity = 0.18 if box.name == "top" else None
            self.server.scene.add_box(
                f"/shelf/{box.name}", dimensions=tuple(box.size), color=SHELF_COLOR, opacity=opacity,
                position=box.pose[:3, 3], wxyz=matrix_to_wxyz(box.pose[:3, :3]))

    def _draw_markers(self) -> None:
        scene = self.ws.scene
        verts, faces = _disc(scene.cylinder.radius * 1.25)
        bases = np.stack([p.base for p in scene.placements]) + [0.0, 0.0, 0.001]
        n = len(bases)
        self.markers = self.server.scene.add_batched_meshes_simple(
            "/placements", verts, faces,
            batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), batched_positions=bases,
            batched_colors=instance_rgb(np.tile(MARKER_COLOR, (n, 1))), lod="off",
            cast_shadow=False, receive_shadow=False)

    def _draw_robot(self) -> None:
        robot = self.ws.robot
        self.server.scene.add_frame(
            "/robot", show_axes=False, position=robot.base_pose[:3, 3], wxyz=matrix_to_wxyz(robot.base_pose[:3, :3]))
        self.urdf: ViserUrdf | None = None
        self.robot_q = np.asarray(self.ws.home, dtype=float).copy()
        self.set_detailed_robot(False)

    def set_detailed_robot(self, detailed: bool) -> None:
        """Draw the robot with the URDF's visual meshes (detailed) or its collision meshes (what the checks use).

        The visual meshes (~100k triangles) render ~40x slower than the collision meshes (~5k) in software
        WebGL, so the light ones are the default. viser's ViserUrdf poses only one of the two sets, so
        switching rebuilds it.
        """
        if self.urdf is not None:
            # Removing the mesh set's root frame takes its subtree along (ViserUrdf.remove() would then
            # warn about each child it finds already removed).
            self.server.scene.remove_by_name("/robot/collision" if self.urdf.show_collision else "/robot/visual")
        path = Path(self.ws.robot.urdf_path)
        self.urdf = ViserUrdf(self.server, _load_urdf(path, collision=not detailed), root_node_name="/robot",
                              load_meshes=detailed, load_collision_meshes=not detailed,
                              collision_mesh_color_override=None if detailed else ROBOT_COLOR)
        self.set_robot(self.robot_q)

    def set_robot(self, q: np.ndarray) -> None:
        """Pose the robot at joint configuration `q` (in `ws.robot.joint_names` order)."""
        urdf = self.urdf
        assert urdf is not None, "set_detailed_robot creates the robot drawing first"
        names = urdf.get_actuated_joint_names()
        by_name = dict(zip(self.ws.robot.joint_names, np.asarray(q, dtype=float)))
        with self.server.atomic():
            urdf.update_cfg(np.array([by_name[n] for n in names]))
        self.robot_q = np.asarray(q, dtype=float).copy()

    # -- objects ------------------------------------------------------------------------------
    def set_objects(self, centres: dict[str, np.ndarray], goals: dict[str, np.ndarray | None],
                    colors: dict[str, tuple[int, int, int]],
                    on_drag: Callable[[str, viser.TransformControlsEvent], None]) -> None:
        """(Re)create every cylinder, its drag gizmo and its goal ghost."""
        for handles in (self.objects, self.ghosts, self.controls):
            for h in handles.values():
                h.remove()
            handles.clear()
        cyl = self.ws.scene.cylinder
        for name, centre in centres.items():
            goal = goals.get(name)
            tc = self.server.scene.add_transform_controls(
                f"/objects/{name}", scale=0.12, active_axes=(True, True, False), disable_rotations=True,
                depth_test=False, position=centre)
            tc.on_update(_bind(on_drag, name))
            self.controls[name] = tc
            self.objects[name] = self.server.scene.add_cylinder(
                f"/objects/{name}/body", radius=cyl.radius, height=cyl.height, color=colors[name])
            self.ghosts[name] = self.server.scene.add_cylinder(
                f"/goals/{name}", radius=cyl.radius * 1.02, height=cyl.height * 1.01, color=colors[name],
                opacity=0.3, cast_shadow=False, receive_shadow=False,
                position=(0.0, 0.0, 0.0) if goal is None else goal, visible=goal is not None)

    def move_object(self, name: str, centre: np.ndarray) -> None:
        """Draw object `name` (and its drag gizmo) at `centre`."""
        self.controls[name].position = np.asarray(centre, dtype=float)

    def set_goal(self, name: str, centre: np.ndarray | None) -> None:
        """Show `name`'s goal ghost at `centre`; None hides it."""
        ghost = self.ghosts[name]
        if centre is None:
            ghost.visible = False
        else:
            ghost.position = np.asarray(centre, dtype=float)
            ghost.visible = True

    def show_goal_markers(self, goal_placements: list[int]) -> None:
        """Highlight the markers of placements that are some object's goal."""
        colors = np.tile(MARKER_COLOR, (len(self.ws.scene.placements), 1))
        colors[list(goal_placements)] = MARKER_GOAL_COLOR
        self.markers.batched_colors = instance_rgb(colors)  # batched colours are linear (see colors.py)
