"""The workbench controller: owns the workspace, SPITE and the problem, and keeps the views in step.

All scene state is server-scoped, so every open tab sees (and edits) the same
scene. Drags go through a `Latest` worker, so a slow SPITE update never
queues stale poses; every edit either succeeds or is refused with a
notification and leaves everything as it was.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import viser
from slrs_app.roadmap_view import RoadmapView
from slrs_app.scene_view import NAMED_COLORS, SceneView, object_colors
from slrs_app.state import Latest, Layout
from slrs_app.tree_view import TreeView

from slrs.core.errors import SlrsError
from slrs.core.progress import ProgressFn, no_progress
from slrs.geometry.obb import aabb_overlap
from slrs.model.scene import SceneSpec, scene_to_toml
from slrs.rearrange.events import TreeNode
from slrs.rearrange.problem import Problem, problem_from_names, random_problem
from slrs.roadmap.workspace import Workspace, load_workspace
from slrs.spite.labels import Spite

# The initial view, tuned on 1280x720 screenshots (benchmarks/workbench.py --screenshot).
CAMERA_DIRECTION = (-1.0, 0.6, 1.0)  # from the scene towards the camera: front (-x), left (+y), above
CAMERA_DISTANCE = 1.45  # for a scene of CAMERA_FRAMED's size; scaled for others
CAMERA_FOV_DEG = 50.0
CAMERA_PAN = 0.30  # metres the view is panned right, so the scene clears the panel on the right of the canvas
CAMERA_FRAMED = (1.29, 0.72)  # the width and height (m) that CAMERA_DISTANCE frames (those of shelf_3x6's view)
TREE_WIDTH = 0.42  # metres the tree's levels spread over (left to right)
TREE_HEIGHT = 1.05  # metres its leaves spread over (top to bottom)
TREE_GAP = 0.04  # between the shelf and the tree, on screen
TREE_ABOVE = 0.15  # the root's height above the shelf's top
CONTACT_TOL = 1e-4  # an object standing on a board touches it; only deeper overlaps count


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


def tree_frame(ws: Workspace) -> dict[str, object]:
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


class PoseRefused(SlrsError):
    """An object cannot stand there (inside a wall, on another object, off the shelf)."""


@dataclass
class _Drag:
    """One object's drag in progress: where it started, who drags it, whether it has ended."""

    origin: np.ndarray
    client: viser.ClientHandle | None
    ended: bool = False


class Workbench:
    """The workbench's state and its views on one viser server."""

    def __init__(self, server: viser.ViserServer, ws: Workspace, spite: Spite | None = None,
                 progress: ProgressFn = no_progress) -> None:
        self.server = server
        server.gui.set_panel_label("slrs workbench")
        self.ws = ws
        self.free_placement = False
        self.click_sets_goal = False
        self.selected: str | None = None
        self.listeners: list[Callable[[], None]] = []  # called after every labels refresh (the panel's read-outs)
        self.messages: list[tuple[str, str]] = []  # recent notifications (title, body), newest last
        self.edit_listeners: list[Callable[[], None]] = []  # called when the problem changes (the solver resets)
        self.lock = threading.RLock()  # SPITE and the problem are touched by the drag worker and GUI threads
        self._drags: dict[str, _Drag] = {}
        self.drag_worker: Latest[tuple[str, np.ndarray, str]] = Latest(self._process_drag, "slrs-drag")
        self.last_drag_s = float("nan")
        self._use(ws, spite if spite is not None else Spite.build(ws, progress=progress))

    def _use(self, ws: Workspace, spite: Spite) -> None:
        """Show workspace `ws` (with its SPITE) and its scene's problem, replacing whatever was shown."""
        with self.lock:
            self.ws, self.spite = ws, spite
            self._drags.clear()
            self.server.scene.reset()
            self._frame_view(ws)
            self.layout = self._layout_from_scene()
            self.scene_view = SceneView(self.server, ws, self._on_marker_click)
            self.roadmap_view = RoadmapView(self.server, ws)
            self.tree_view = TreeView(self.server, on_click=self._on_tree_click, **tree_frame(ws))
            self.preview: TreeNode | None = None
            self.tree_problem: Problem | None = None  # the problem whose tree is drawn (for previews)
            self._sync_objects()

    def _frame_view(self, ws: Workspace) -> None:
        """Point the initial camera at this workspace. viser moves tabs whose camera nobody has touched yet,
        including tabs opened while the workspace loaded; tabs whose view was moved keep it."""
        position, look_at = camera_pose(ws)
        cam = self.server.initial_camera
        cam.position, cam.look_at, cam.fov = position, look_at, float(np.deg2rad(CAMERA_FOV_DEG))

    # -- problem <-> SPITE ----------------------------------------------------------------------
    def _layout_from_scene(self) -> Layout:
        scene = self.ws.scene
        names = list(scene.object_names)
        start = scene.start if scene.start is not None else list(range(len(names)))
        goal = scene.goal if scene.goal is not None else [None] * len(names)
        centres = scene.object_centres()
        return Layout(names, {n: centres[p].copy() for n, p in zip(names, start)},
                       dict(zip(names, goal)), dict(zip(names, start)))

    def _sync_objects(self) -> None:
        """Redraw every object from the problem and make SPITE see exactly that arrangement."""
        p = self.layout
        self.spite.set_arrangement({n: p.centres[n] for n in p.names})
        self.preview = None
        centres = self.ws.scene.object_centres()
        self.colors = object_colors(self.ws, p.names)
        self.scene_view.set_objects(
            p.centres, {n: None if g is None else centres[g] for n, g in p.goals.items()}, self.colors, self._on_drag)
        self.scene_view.show_goal_markers([g for g in p.goals.values() if g is not None])
        if self.selected not in p.names:
            self.selected = p.names[0] if p.names else None
        self.refresh_labels()

    def refresh_labels(self) -> None:
        """Send SPITE's current labels to the edge drawing and redo the best-path highlight."""
        self.roadmap_view.set_labels(self.spite.edge_labels())
        self.roadmap_view.show_path(self.best_path_edges())
        for fn in self.listeners:
            fn()

    # -- editing the problem ----------------------------------------------------------------------
    def select(self, name: str) -> None:
        """Make `name` the object whose best path is highlighted (and whose goal clicks set)."""
        with self.lock:
            self.selected = name
            self.refresh_labels()

    def add_object(self) -> str:
        """Put a new cylinder on the first free placement; returns its name."""
        with self.lock:
            p = self.layout
            taken = {i for i in p.placement_of.values() if i is not None}
            free = [i for i in range(len(self.ws.scene.placements)) if i not in taken]
            free = [i for i in free if self._fits(i)]
            if not free:
                raise PoseRefused("no free placement left for another object")
            name = next(n for n in (*NAMED_COLORS, *(f"obj{i}" for i in range(100))) if n not in p.names)
            p.names.append(name)
            p.centres[name] = self.ws.scene.object_centres()[free[0]].copy()
            p.placement_of[name] = free[0]
            p.goals[name] = None
            self.selected = name
            self._sync_objects()
        self._edited()
        return name

    def remove_object(self, name: str) -> None:
        with self.lock:
            p = self.layout
            if name not in p.names:
                raise PoseRefused(f"no object named {name!r}")
            p.names.remove(name)
            for d in (p.centres, p.placement_of, p.goals):
                d.pop(name, None)
            self._sync_objects()
        self._edited()

    def set_goal(self, name: str, placement: int | None) -> None:
        """Make `placement` (an index) the goal of `name`; None clears it. Two objects cannot share a goal."""
        with self.lock:
            p = self.layout
            pl = self.ws.scene.placements
            for other, g in p.goals.items():
                if other != name and placement is not None and g == placement:
                    raise PoseRefused(f"{pl[placement].name} is already the goal of {other}")
            p.goals[name] = placement
            centre = None if placement is None else self.ws.scene.object_centres()[placement]
            self.scene_view.set_goal(name, centre)
            self.scene_view.show_goal_markers([g for g in p.goals.values() if g is not None])
            self.refresh_labels()
        self._edited()

    def random_problem(self, seed: int, n_objects: int | None = None) -> None:
        """Replace the problem by a random one (slrs.problem.random_problem), keeping the object names."""
        names = list(self.layout.names)
        n = n_objects or len(names) or 3
        names = (names + [c for c in NAMED_COLORS if c not in names])[:n]
        prob = random_problem(self.ws, n, seed, names=names)
        self._set_problem(prob.names, prob.start, prob.goal)

    def _set_problem(self, names: Sequence[str], start: Sequence[int], goal: Sequence[int | None]) -> None:
        with self.lock:
            centres = self.ws.scene.object_centres()
            self.layout = Layout(list(names), {n: centres[p].copy() for n, p in zip(names, start)},
                                 dict(zip(names, goal)), dict(zip(names, start)))
            self._sync_objects()
        self._edited()

    def solver_problem(self) -> Problem:
        """The edited problem as slrs sees it; every object must stand on a placement and have a goal."""
        p, pl = self.layout, self.ws.scene.placements
        for n in p.names:
            if p.placement_of.get(n) is None:
                raise PoseRefused(f"{n} stands off the placement grid; drop it on a placement to plan")
            if p.goals.get(n) is None:
                raise PoseRefused(f"{n} has no goal; tick 'Click sets goal' and click a placement")
        return problem_from_names(self.ws, [pl[p.placement_of[n]].name for n in p.names],
                                  [pl[p.goals[n]].name for n in p.names], list(p.names))

    def resync(self) -> None:
        """Put SPITE, the objects and the robot back on the edited problem (after the solver or a replay moved them)."""
        with self.lock:
            self.spite.set_arrangement({n: self.layout.centres[n] for n in self.layout.names})
            self.show_centres({n: self.layout.centres[n] for n in self.layout.names})
            self.scene_view.set_robot(self.ws.home)
            self.preview = None
            self.refresh_labels()

    def show_centres(self, centres: dict[str, np.ndarray]) -> None:
        """Draw the objects at `centres` without changing the problem (tree-node previews, plan replay)."""
        with self.server.atomic():
            for name, c in centres.items():
                if name in self.scene_view.controls:
                    self.scene_view.move_object(name, c)

    def _edited(self) -> None:
        for fn in self.edit_listeners:
            fn()

    def _on_marker_click(self, event: viser.SceneNodePointerEvent) -> None:
        if not self.click_sets_goal or self.selected is None or event.instance_index is None:
            return
        try:
            self.set_goal(self.selected, int(event.instance_index))
        except SlrsError as e:
            self.notify("Refused", str(e), event.client, color="red")

    def _fits(self, placement: int) -> bool:
        centre = self.ws.scene.object_centres()[placement]
        return self.layout.overlapping(centre, 2 * self.ws.scene.cylinder.radius) is None

    # -- files ----------------------------------------------------------------------------------------
    def scene_spec(self) -> SceneSpec:
        """The scene file's spec with the problem as currently edited (objects must stand on placements)."""
        p = self.layout
        pl = self.ws.scene.placements
        off = [n for n in p.names if p.placement_of.get(n) is None]
        if off:
            raise PoseRefused(f"cannot save: {', '.join(off)} stand off the placement grid (turn off free placement and drop them on one)")
        spec = self.ws.scene.spec
        colors = [list(self.colors[n]) for n in p.names]
        goals = [p.goals[n] for n in p.names]
        objects = spec.objects.model_copy(update={
            "names": list(p.names), "colors": colors,
            "start": [pl[p.placement_of[n]].name for n in p.names],
            "goal": None if any(g is None for g in goals) else [pl[g].name for g in goals]})
        return spec.model_copy(update={"objects": objects})

    def scene_file(self) -> tuple[str, bytes]:
        """(file name, TOML bytes) of the edited scene, for a browser download (read back by slrs.load_scene)."""
        spec = self.scene_spec()
        return f"{spec.name}.toml", scene_to_toml(spec).encode()

    def save(self, path: Path) -> Path:
        """Write the edited scene as TOML to `path` (read back by slrs.scene.load_scene)."""
        text = scene_to_toml(self.scene_spec())
        path = Path(path)
        if path.suffix != ".toml":
            raise PoseRefused(f"scene files end in .toml, not {path.name!r}")
        try:
            path.write_text(text)
        except OSError as e:
            raise PoseRefused(f"cannot write {path}: {e.strerror}") from None
        return path

    def load(self, scene: str | Path, client: viser.ClientHandle | None = None) -> None:
        """Load another scene (bundled name or file), building its roadmap if needed, with progress shown."""
        targets = [client] if client is not None else list(self.server.get_clients().values())
        notes = [c.add_notification("Loading scene", str(scene), loading=True, with_close_button=False) for c in targets]

        def progress(stage: str, done: int, total: int) -> None:
            for n in notes:
                n.body = f"{stage}: {done}/{total}"

        try:
            ws = load_workspace(scene, progress=progress)
            self._use(ws, Spite.build(ws, progress=progress))
        finally:
            for n in notes:
                n.remove()
        self._edited()

    def _on_tree_click(self, node: TreeNode, event: viser.SceneNodePointerEvent) -> None:
        self.preview_node(node)

    def preview_node(self, node: TreeNode) -> None:
        """Show a search-tree node's arrangement on the shelf, with SPITE's labels for it (the problem is kept)."""
        prob = self.tree_problem
        if prob is None:
            return
        with self.lock:
            C = self.ws.scene.object_centres()
            centres = {n: C[p] for n, p in zip(prob.names, node.arrangement)}
            self.spite.set_arrangement(centres)
            self.show_centres(centres)
            self.preview = node
            self.refresh_labels()

    def best_path_edges(self) -> np.ndarray | None:
        """Edges of SPITE's best transfer path of the selected object from where it stands to its goal."""
        name = self.selected
        if name is None or self.layout.goals.get(name) is None:
            return None
        src = self.nearest_placement(self.layout.centres[name])
        dst = self.layout.goals[name]
        g = self.ws.grasps
        best = None
        for a in self.ws.roadmap.pregrasp_node[g.of_placement(src)]:
            for b in self.ws.roadmap.pregrasp_node[g.of_placement(dst)]:
                if a == b:
                    continue
                est = self.spite.best_path(int(a), int(b), held=True)
                if est is not None and (best is None or est.likelihood > best.likelihood):
                    best = est
        return None if best is None else np.asarray(best.edges)

    # -- where an object may stand ---------------------------------------------------------------
    def nearest_placement(self, centre: np.ndarray, exclude: str | None = None) -> int:
        """Index of the placement nearest to `centre` (on its level), free of objects but `exclude`'s."""
        centres = self.ws.scene.object_centres()
        d = np.linalg.norm(centres - centre, axis=1)
        if exclude is not None:
            others = self.layout.others(exclude)
            if len(others):
                taken = np.linalg.norm(centres[:, None, :2] - others[None, :, :2], axis=2).min(axis=1)
                d[taken < 2 * self.ws.scene.cylinder.radius] = np.inf
        return int(np.argmin(d))

    def check_pose(self, name: str, centre: np.ndarray) -> None:
        """Raise PoseRefused unless object `name` can stand upright at `centre`."""
        scene = self.ws.scene
        cyl = scene.cylinder
        box = cyl.aabb_at(centre)
        shrunk = box + np.array([[CONTACT_TOL] * 3, [-CONTACT_TOL] * 3])
        for b in scene.shelf_boxes:
            if aabb_overlap(shrunk[None], b.aabb())[0]:
                raise PoseRefused(f"{name} at ({centre[0]:.3f}, {centre[1]:.3f}) would be inside the {b.name.replace('_', ' ')}")
        boards = [b.aabb() for b in scene.shelf_boxes if b.name.startswith("board")]
        bottom = centre[2] - cyl.height / 2.0
        on_board = any(abs(bottom - bb[1, 2]) < 1e-3 and np.all(centre[:2] >= bb[0, :2]) and np.all(centre[:2] <= bb[1, :2])
                       for bb in boards)
        if not on_board:
            raise PoseRefused(f"{name} at ({centre[0]:.3f}, {centre[1]:.3f}) would be off the shelf")
        other = self.layout.overlapping(centre, 2 * cyl.radius, exclude=name)
        if other is not None:
            raise PoseRefused(f"{name} would overlap {other}")

    # -- dragging ----------------------------------------------------------------------------------
    def _on_drag(self, name: str, event: viser.TransformControlsEvent) -> None:
        self.drag(name, np.array(event.target.position, dtype=float), event.phase, event.client)

    def drag(self, name: str, centre: np.ndarray, phase: str, client: viser.ClientHandle | None = None) -> None:
        """Handle one drag event ("start", "update" or "end"); tests and the benchmark call this directly."""
        with self.lock:
            d = self._drags.get(name)
            if phase == "update" and d is not None and d.ended:
                return  # callbacks run on a thread pool: a late update of a drag that has ended
            if phase == "start" or d is None:
                d = self._drags[name] = _Drag(self.layout.centres[name].copy(), client)
            d.ended = phase == "end"
        self.drag_worker.submit((name, np.asarray(centre, dtype=float), phase))

    def _process_drag(self, item: tuple[str, np.ndarray, str]) -> None:
        name, centre, phase = item
        if name not in self.layout.centres:
            return  # removed meanwhile
        t0 = time.perf_counter()
        # The gizmo moves in the board plane; keep the height of the board the object stands on.
        centre = np.array([centre[0], centre[1], self.layout.centres[name][2]])
        if phase == "end":
            self._drop(name, centre)
        else:
            with self.lock:
                try:
                    self.check_pose(name, centre)
                    self._place_in_spite(name, centre)
                except SlrsError:
                    return  # mid-drag through an impossible pose: keep the last good labels
                self.layout.centres[name] = centre
                self.layout.placement_of[name] = None
                self.roadmap_view.set_labels(self.spite.edge_labels())
        self.last_drag_s = time.perf_counter() - t0

    def _drop(self, name: str, centre: np.ndarray) -> None:
        """Release: snap (unless free placement is on), or refuse and put the object back."""
        with self.lock:
            drag = self._drags.get(name)
            origin = drag.origin if drag else self.layout.centres[name]
            target, placement = centre, None
            try:
                self.check_pose(name, centre)  # the pose it was let go at must be possible, snapped or not
                if not self.free_placement:
                    placement = self.nearest_placement(centre, exclude=name)
                    target = self.ws.scene.object_centres()[placement].copy()
                    self.check_pose(name, target)
                self._place_in_spite(name, target)
            except SlrsError as e:
                self.notify("Move refused", f"{e}; {name} goes back.", drag.client if drag else None, color="red")
                target = origin
                placement = self._placement_at(origin)
                self._place_in_spite(name, target)
            self.layout.centres[name] = target
            self.layout.placement_of[name] = placement if placement is not None else self._placement_at(target)
            self.scene_view.move_object(name, target)
            self.refresh_labels()
        self._edited()

    def _place_in_spite(self, name: str, centre: np.ndarray) -> None:
        # The solver moves SPITE's objects around; set the whole arrangement so SPITE matches the layout.
        self.spite.set_arrangement({**{n: self.layout.centres[n] for n in self.layout.names}, name: centre})

    def _placement_at(self, centre: np.ndarray) -> int | None:
        d = np.linalg.norm(self.ws.scene.object_centres() - centre, axis=1)
        return int(np.argmin(d)) if d.min() < 1e-6 else None

    # -- messages -----------------------------------------------------------------------------------
    def notify(self, title: str, body: str, client: viser.ClientHandle | None = None, color: str | None = None) -> None:
        """A notification to `client`, or to every connected tab when the action had no client."""
        self.messages.append((title, body))
        del self.messages[:-50]
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            c.add_notification(title, body, auto_close_seconds=6.0, color=color)
