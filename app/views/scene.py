"""The physical scene in viser: shelf, static obstacles, robot, objects with goal ghosts, and placement markers.

Everything here is server-scoped, so every browser tab sees the same scene.
The view only draws; deciding where an object may stand is the model's job
(slrs_app.model.rules). Objects and obstacles are drawn from their shape's own
mesh (slrs `Shape.mesh()`), whatever the shape.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

import numpy as np
import viser
import yourdfpy
from slrs_app.views.colors import instance_rgb
from viser.extras import ViserUrdf

from slrs import Shape, Workspace
from slrs.drawing import matrix_to_wxyz, resolve_uri, urdf_bytes

SHELF_COLOR = (196, 170, 130)
MARKER_COLOR = (150, 150, 160)
ROBOT_COLOR = (0.68, 0.71, 0.76)
MARKER_GOAL_COLOR = (250, 250, 250)
OBSTACLE_COLOR = (150, 120, 95)
FAST_KEY_FROM = (-1.0, 0.8, 2.0)  # where the fast-rendering key light shines from (towards the origin)


def _load_urdf(path: Path, collision: bool) -> yourdfpy.URDF:
    # urdf_bytes: a xacro description (the Franka FR3's) expanded as the planner read it.
    return yourdfpy.URDF.load(io.BytesIO(urdf_bytes(path)),
                              filename_handler=lambda fname: str(resolve_uri(fname, path.parent)),
                              load_meshes=not collision, build_scene_graph=not collision,
                              load_collision_meshes=collision, build_collision_scene_graph=collision)


def _bind(on_drag: Callable[[str, viser.TransformControlsEvent], None],
          name: str) -> Callable[[viser.TransformControlsEvent], Coroutine[Any, Any, None]]:
    """The gizmo callback of object `name`: async, so viser runs it on its event loop in message order (sync
    callbacks go to a thread pool, where a drag's start could run after its end and leave the object between
    placements). `on_drag` must not block: the editor only queues the event."""
    async def cb(event: viser.TransformControlsEvent) -> None:
        on_drag(name, event)
    return cb


def _pose(x: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """A 4x4 pose from a pose or a centre."""
    a = np.asarray(x, dtype=float)
    if a.shape == (4, 4):
        return a
    T = np.eye(4)
    T[:3, 3] = a
    return T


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
        self.fast = False  # simple lights instead of the environment map (set_fast_rendering)
        self.objects: dict[str, viser.MeshHandle] = {}
        self.ghosts: dict[str, viser.MeshHandle] = {}
        self.controls: dict[str, viser.TransformControlsHandle] = {}
        self._draw_shelf()
        self._draw_obstacles()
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

    def _draw_obstacles(self) -> None:
        for ob in self.ws.scene.obstacles:
            m = ob.shape.mesh()
            self.server.scene.add_mesh_simple(
                f"/obstacles/{ob.name}", np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32),
                color=OBSTACLE_COLOR, position=ob.pose[:3, 3], wxyz=matrix_to_wxyz(ob.pose[:3, :3]))

    def _draw_markers(self) -> None:
        scene = self.ws.scene
        reach = max(float(np.max(s.footprint_half(0.0))) for s in scene.shapes)  # the widest object's half size
        verts, faces = _disc(reach * 1.25)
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

    def set_fast_rendering(self, fast: bool) -> None:
        """Light the scene with a hemisphere and a key light (no shadows) instead of viser's environment map and
        shadowed default lights: in software WebGL the environment lighting costs most of a frame (measured 4x
        the frame rate without it, benchmarks/workbench.py), at the price of flatter shading."""
        scene = self.server.scene
        self.fast = fast
        if fast:
            scene.configure_environment_map(None)
            scene.configure_default_lights(enabled=False, cast_shadow=False)
            # (three.js lights take their direction from their position: the sky is up, the key light comes from
            # the front left and above, like the initial camera)
            scene.add_light_hemisphere("/lights/sky", sky_color=(255, 255, 255), ground_color=(110, 100, 90),
                                       intensity=1.6, position=(0.0, 0.0, 1.0))
            scene.add_light_directional("/lights/key", color=(255, 255, 255), intensity=2.0,
                                        position=FAST_KEY_FROM, cast_shadow=False)
        else:
            scene.remove_by_name("/lights")
            scene.configure_default_lights(enabled=True, cast_shadow=True)
            scene.configure_environment_map()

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
        self.set_robot(self.robot_q, force=True)

    def set_robot(self, q: np.ndarray, force: bool = False) -> None:
        """Pose the robot at joint configuration `q` (in `ws.robot.joint_names` order); nothing is sent when it
        already stands there (every edit puts it back at home) unless `force`."""
        urdf = self.urdf
        assert urdf is not None, "set_detailed_robot creates the robot drawing first"
        if not force and np.array_equal(np.asarray(q, dtype=float), self.robot_q):
            return
        names = urdf.get_actuated_joint_names()
        # The joints off the chain (a gripper's fingers) at the values the checks hold them at.
        by_name = {**self.ws.robot.held_joints, **dict(zip(self.ws.robot.joint_names, np.asarray(q, dtype=float)))}
        with self.server.atomic():
            urdf.update_cfg(np.array([by_name[n] for n in names]))
        self.robot_q = np.asarray(q, dtype=float).copy()

    # -- objects ------------------------------------------------------------------------------
    def set_objects(self, poses: dict[str, np.ndarray], goals: dict[str, np.ndarray | None],
                    colors: dict[str, tuple[int, int, int]],
                    on_drag: Callable[[str, viser.TransformControlsEvent], None],
                    shapes: dict[str, Shape] | None = None) -> None:
        """(Re)create every object (its shape's mesh; default the scene's first shape), its drag gizmo and its
        goal ghost, at poses (4x4, or centres)."""
        for handles in (self.objects, self.ghosts, self.controls):
            for h in handles.values():
                h.remove()
            handles.clear()
        for name, pose in poses.items():
            shape = (shapes or {}).get(name, self.ws.scene.shapes[0])
            m = shape.mesh()
            V, F = np.asarray(m.vertices, np.float32), np.asarray(m.faces, np.uint32)
            goal = goals.get(name)
            T = _pose(pose)
            tc = self.server.scene.add_transform_controls(
                f"/objects/{name}", scale=0.12, active_axes=(True, True, False), disable_rotations=True,
                depth_test=False, position=T[:3, 3], wxyz=matrix_to_wxyz(T[:3, :3]))
            tc.on_update(_bind(on_drag, name))
            self.controls[name] = tc
            self.objects[name] = self.server.scene.add_mesh_simple(f"/objects/{name}/body", V, F, color=colors[name])
            G = _pose((0.0, 0.0, 0.0) if goal is None else goal)
            self.ghosts[name] = self.server.scene.add_mesh_simple(
                f"/goals/{name}", V * 1.02, F, color=colors[name], opacity=0.3, cast_shadow=False,
                receive_shadow=False, position=G[:3, 3], wxyz=matrix_to_wxyz(G[:3, :3]), visible=goal is not None)

    def move_object(self, name: str, pose: np.ndarray) -> None:
        """Draw object `name` (and its drag gizmo) at `pose` (4x4, or a centre)."""
        T = _pose(pose)
        self.controls[name].position = T[:3, 3]
        self.controls[name].wxyz = matrix_to_wxyz(T[:3, :3])

    def resend_objects(self) -> None:
        """Send every object's pose again, to every tab, even where the server thinks a tab has it already.

        viser keeps one buffer of pose messages for all tabs and lets a newer message of a node replace an
        older one, also when the newer one skips a tab (the broadcast of a drag update skips the dragging tab):
        when a drop's pose and a drag update of the same object race, the dragging tab can miss the drop.
        Setting a different pose and then the real one in one atomic block queues one message for every tab.
        """
        with self.server.atomic():
            for h in self.controls.values():
                pos, wxyz = np.array(h.position, dtype=float), np.array(h.wxyz, dtype=float)
                h.position = pos + 1.0
                h.position = pos
                h.wxyz = -wxyz  # the same rotation, but other numbers
                h.wxyz = wxyz

    def set_goal(self, name: str, pose: np.ndarray | None) -> None:
        """Show `name`'s goal ghost at `pose` (4x4, or a centre); None hides it."""
        ghost = self.ghosts[name]
        if pose is None:
            ghost.visible = False
        else:
            T = _pose(pose)
            ghost.position = T[:3, 3]
            ghost.wxyz = matrix_to_wxyz(T[:3, :3])
            ghost.visible = True

    def show_goal_markers(self, goal_placements: list[int]) -> None:
        """Highlight the markers of placements that are some object's goal."""
        colors = np.tile(MARKER_COLOR, (len(self.ws.scene.placements), 1))
        colors[list(goal_placements)] = MARKER_GOAL_COLOR
        self.markers.batched_colors = instance_rgb(colors)  # batched colours are linear (see colors.py)
