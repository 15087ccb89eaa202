"""The problem editor: the workbench's domain state and rules, with no viser in sight.

It owns the edited problem (`Layout`), keeps SPITE on exactly that arrangement,
applies the pose and drop rules to drags, answers "the selected object's best
transfer path", and tells its listener (the workbench's views) what changed.
Every edit either succeeds or raises `PoseRefused` (a drop is refused with a
message to the listener) and leaves everything as it was.

Drags come from viser's thread pool, GUI callbacks and the solver's thread, so
SPITE and the problem are touched only under `lock`; drag updates go through
a `Latest` worker, so a slow SPITE update never queues stale poses.
"""

from __future__ import annotations

import copy
import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from slrs_app.model.latest import Latest
from slrs_app.model.layout import (
    Layout,
    layout_from_scene,
    layout_on_placements,
    new_object_name,
    object_colors,
)
from slrs_app.model.rules import (
    PoseRefused,
    check_pose,
    free_placements,
    nearest_free_placement,
    nearest_placement,
    placement_at,
)

from slrs import (
    Problem,
    SceneSpec,
    Shape,
    SlrsError,
    Spite,
    TreeNode,
    Workspace,
    problem_from_names,
    random_problem,
    scene_to_toml,
    transfer_estimate,
)

DRAG_PHASES = ("start", "update", "end")


class EditorListener:
    """What the editor tells its views. Every method is a no-op here, so tests can drive an Editor alone.

    `client` arguments are opaque: whatever the caller passed along with the action (the browser tab that
    caused it), or None.
    """

    def objects_reset(self) -> None:
        """Objects were added, removed or recoloured, or the problem replaced: redraw every object."""

    def goal_set(self, name: str) -> None:
        """`name`'s goal changed (the goal markers changed with it)."""

    def objects_shown(self, poses: dict[str, np.ndarray], robot: np.ndarray | None) -> None:
        """Draw these objects at these poses (4x4; a move, a tree-node preview, back to the problem, a replay
        frame), and the robot at configuration `robot` unless it is None."""

    def labels_changed(self, labels: np.ndarray) -> None:
        """SPITE's edge labels changed mid-drag (nothing else did)."""

    def labels_refreshed(self, labels: np.ndarray, best_path: np.ndarray | None) -> None:
        """SPITE's edge labels and the selected object's best transfer path (roadmap edge rows, or None), after
        any change to the problem, the selection or the arrangement shown."""

    def edited(self) -> None:
        """The problem changed: a search or plan of the old one is stale."""

    def refused(self, title: str, body: str, client: object | None) -> None:
        """An action of `client` was refused (the problem is unchanged)."""


def _whole(value: float, field: str, lo: int, hi: int) -> int:
    """`value` as an int in lo..hi, or PoseRefused naming the field (number fields send floats, maybe NaN)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
            or not np.isfinite(value) or value != int(value) or not lo <= value <= hi:
        raise PoseRefused(f"{field}: must be a whole number in {lo}..{hi}, not {value!r}")
    return int(value)


@dataclass
class _Drag:
    """One object's drag in progress: where it started, who drags it, whether it has ended."""

    origin: np.ndarray
    client: object | None
    ended: bool = False


class Editor:
    """The edited problem on workspace `ws`, kept in step with `spite`; changes go to `listener`."""

    def __init__(self, ws: Workspace, spite: Spite, listener: EditorListener | None = None) -> None:
        self.listener = listener if listener is not None else EditorListener()
        self.lock = threading.RLock()
        self.free_placement = False  # drops stay where they are let go instead of snapping to a placement
        self.click_sets_goal = False  # clicking a placement makes it the selected object's goal
        self.selected: str | None = None  # whose best path is highlighted and whose goal clicks set
        self._drags: dict[str, _Drag] = {}
        self._drag_lock = threading.Lock()  # guards _drags only, held for microseconds
        self.drag_worker: Latest[tuple[str, np.ndarray, str]] = Latest(self._process_drag, "slrs-drag")
        self._load(ws, spite)

    # -- workspace and problem -----------------------------------------------------------------
    def _load(self, ws: Workspace, spite: Spite) -> None:
        self.ws, self.spite = ws, spite
        self._drags.clear()
        self.layout = layout_from_scene(ws.scene)
        self._arrange()

    def use(self, ws: Workspace, spite: Spite) -> None:
        """Edit workspace `ws` (with its SPITE) and its scene's problem, replacing whatever was edited."""
        with self.lock:
            self._load(ws, spite)
            self.listener.objects_reset()
            self.refresh_labels()

    def snapshot(self) -> tuple[Workspace, Spite, Layout]:
        """What `restore` puts back: the workspace, its SPITE and a copy of the edited problem."""
        with self.lock:
            return self.ws, self.spite, copy.deepcopy(self.layout)

    def restore(self, kept: tuple[Workspace, Spite, Layout]) -> None:
        """Edit a `snapshot` again (a scene load that failed half-way puts the old scene back, as it was edited)."""
        with self.lock:
            self.ws, self.spite = kept[0], kept[1]
            self._drags.clear()
            self.layout = copy.deepcopy(kept[2])
            self._sync()

    def _arrange(self) -> None:
        """SPITE sees exactly the layout's objects, and the selection names one of them (or nothing)."""
        names = self.layout.names
        self.spite.set_arrangement(self.layout.placed_arrangement(self.ws.scene))
        if self.selected not in names:
            self.selected = names[0] if names else None

    def _sync(self) -> None:
        """After objects were added, removed or replaced: SPITE, the drawing and the labels follow."""
        self._arrange()
        self.listener.objects_reset()
        self.refresh_labels()

    @property
    def colors(self) -> dict[str, tuple[int, int, int]]:
        """Each object's colour (the scene file's, else its name's, else a palette entry)."""
        return object_colors(self.ws.scene, self.layout.names)

    def goal_centres(self) -> dict[str, np.ndarray | None]:
        """Each object's goal pose (4x4, its shape standing on the goal placement; None: no goal)."""
        sc, p = self.ws.scene, self.layout
        return {n: None if g is None else sc.object_pose(g, p.shape_of(n)) for n, g in p.goals.items()}

    def shapes(self) -> dict[str, Shape]:
        """Each object's shape (a slrs Shape), by name."""
        return {n: self.ws.scene.shapes[self.layout.shape_of(n)] for n in self.layout.names}

    def goal_placements(self) -> list[int]:
        """Placements that are some object's goal."""
        return [g for g in self.layout.goals.values() if g is not None]

    def refresh_labels(self) -> None:
        """Tell the listener SPITE's current labels and the selected object's best transfer path."""
        best = self.best_path_edges()
        self.listener.labels_refreshed(self.spite.edge_labels(), best)

    def best_path_edges(self) -> np.ndarray | None:
        """Roadmap edge rows of the transfer path sLRS's weighting would use to move the selected object from
        where it stands to its goal in the edited problem (slrs.transfer_estimate; also when none of its edges
        is known free yet); None without a goal or a path. Objects off the grid count as standing on their
        nearest placement. SPITE is left showing what it showed before."""
        p, name = self.layout, self.selected
        goal = None if name is None else p.goals.get(name)
        if name is None or goal is None:
            return None
        with self.lock:
            arr = tuple(at if (at := p.placement_of.get(n)) is not None
                        else nearest_placement(self.ws.scene, p, p.centres[n], n) for n in p.names)
            shown = self.spite.placed  # shapes and poses too, so a carried box comes back turned as it was
            try:
                est = transfer_estimate(self.ws, self.spite, p.names, arr, p.names.index(name), goal,
                                       any_path=True, shapes=[p.shape_of(n) for n in p.names])
            finally:
                self.spite.set_arrangement(shown)
        return None if est.edges is None else np.asarray(est.edges)

    # -- editing -----------------------------------------------------------------------------------
    def select(self, name: str) -> None:
        """Make `name` the object whose best path is highlighted (and whose goal clicks set)."""
        with self.lock:
            self.selected = name
            self.refresh_labels()

    def add_object(self, shape: int = 0) -> str:
        """Put a new object of the scene's shape `shape` on the first free placement; returns its name."""
        with self.lock:
            p, sc = self.layout, self.ws.scene
            if not 0 <= shape < len(sc.shapes):
                raise PoseRefused(f"no object shape {shape} (the scene has {len(sc.shapes)})")
            free = free_placements(sc, p, shape)
            if not free:
                raise PoseRefused("no free placement left for another object")
            name = new_object_name(p.names)
            p.names.append(name)
            p.centres[name] = sc.object_centres(shape)[free[0]]
            p.placement_of[name] = free[0]
            p.shapes[name] = shape
            p.yaws[name] = sc.placements[free[0]].yaw
            p.goals[name] = None
            self.selected = name
            self._sync()
        self.listener.edited()
        return name

    def remove_object(self, name: str) -> None:
        """Take object `name` off the shelf (and out of the problem)."""
        with self.lock:
            p = self.layout
            if name not in p.names:
                raise PoseRefused(f"no object named {name!r}")
            p.names.remove(name)
            for d in (p.centres, p.placement_of, p.goals, p.shapes, p.yaws):
                d.pop(name, None)
            self._sync()
        self.listener.edited()

    def set_goal(self, name: str, placement: int | None) -> None:
        """Make `placement` (an index) the goal of `name`; None clears it. Two objects cannot share a goal."""
        with self.lock:
            p = self.layout
            if name not in p.names:
                raise PoseRefused(f"no object named {name!r}")
            pl = self.ws.scene.placements
            if placement is not None and not 0 <= placement < len(pl):
                raise PoseRefused(f"no placement {placement} (the scene has {len(pl)})")
            for other, g in p.goals.items():
                if other != name and placement is not None and g == placement:
                    raise PoseRefused(f"{pl[placement].name} is already the goal of {other}")
            p.goals[name] = placement
            self.listener.goal_set(name)
            self.refresh_labels()
        self.listener.edited()

    def click_placement(self, placement: int, client: object | None = None) -> None:
        """A click on a placement marker: the selected object's goal, when 'click sets goal' is on."""
        if not self.click_sets_goal or self.selected is None:
            return
        try:
            self.set_goal(self.selected, int(placement))
        except SlrsError as e:
            self.listener.refused("Refused", str(e), client)

    def random_problem(self, seed: float, n_objects: float | None = None) -> None:
        """Replace the problem by a random one (slrs.random_problem), keeping the object names.

        `seed` and `n_objects` come straight from number fields: anything but a whole number in range (a seed
        of -1, NaN, more objects than placements) is refused with a message, and the problem is kept."""
        seed_i = _whole(seed, "Seed", 0, 2**32 - 1)
        names = list(self.layout.names)
        n = _whole(n_objects, "Objects", 1, len(self.ws.scene.placements)) if n_objects else len(names) or 3
        names = names[:n]
        while len(names) < n:  # colour names first, then obj0, obj1, ... (more objects than colours)
            names.append(new_object_name(names))
        shapes = [self.layout.shapes[m] if m in self.layout.shapes else s
                  for m, s in zip(names, self.ws.scene.shapes_for(names))]
        prob = random_problem(self.ws, n, seed_i, names=names, shapes=shapes)
        self.set_problem(prob.names, prob.start, prob.goal, prob.shapes)

    def set_problem(self, names: Sequence[str], start: Sequence[int], goal: Sequence[int | None],
                    shapes: Sequence[int] | None = None) -> None:
        """Objects `names` (of scene shapes `shapes`, default by name) on placements `start` with goals `goal`
        (indices), replacing the problem."""
        with self.lock:
            self.layout = layout_on_placements(self.ws.scene, list(names), list(start), list(goal),
                                               None if shapes is None else list(shapes))
            self._sync()
        self.listener.edited()

    def solver_problem(self) -> Problem:
        """The edited problem as slrs sees it; every object must stand on a placement and have a goal."""
        p, pl = self.layout, self.ws.scene.placements
        start, goal = [], []
        for n in p.names:
            at, to = p.placement_of.get(n), p.goals.get(n)
            if at is None:
                raise PoseRefused(f"{n} stands off the placement grid; drop it on a placement to plan")
            if to is None:
                raise PoseRefused(f"{n} has no goal; tick 'Click sets goal' and click a placement")
            start.append(pl[at].name)
            goal.append(pl[to].name)
        return problem_from_names(self.ws, start, goal, list(p.names), [p.shape_of(n) for n in p.names])

    # -- showing other arrangements ---------------------------------------------------------------
    def resync(self) -> None:
        """Put SPITE, the objects and the robot back on the edited problem (after the solver, a preview or a
        replay moved them)."""
        with self.lock:
            self.spite.set_arrangement(self.layout.placed_arrangement(self.ws.scene))
            self.listener.objects_shown(self.layout.poses(), self.ws.home)
            self.refresh_labels()

    def preview(self, problem: Problem, node: TreeNode) -> None:
        """Show a search-tree node's arrangement of `problem`, with SPITE's labels for it (the edited problem is
        kept; `resync` returns to it)."""
        with self.lock:
            sc = self.ws.scene
            placed = {n: sc.placed(p, s, n) for n, p, s in zip(problem.names, node.arrangement, problem.shapes)}
            self.spite.set_arrangement(placed)
            self.listener.objects_shown({n: o.pose for n, o in placed.items()}, None)
            self.refresh_labels()

    # -- where an object may stand ----------------------------------------------------------------
    def check_pose(self, name: str, centre: np.ndarray) -> None:
        """Raise PoseRefused unless object `name` can stand upright at `centre` (rules.check_pose)."""
        check_pose(self.ws.scene, self.layout, name, centre)

    def nearest_placement(self, centre: np.ndarray, exclude: str | None = None) -> int:
        """The placement nearest to `centre`, clear of the objects but `exclude` when given
        (rules.nearest_placement)."""
        return nearest_placement(self.ws.scene, self.layout, centre, exclude)

    # -- dragging -----------------------------------------------------------------------------------
    def drag(self, name: str, centre: np.ndarray, phase: str, client: object | None = None) -> None:
        """Handle one drag event ("start", "update" or "end") of object `name` at `centre`.

        Updates move the object (and SPITE) when the pose is possible and are skipped otherwise; the end drops it:
        snapped to the nearest free placement (unless free placement is on), or refused and put back where the
        drag started. The work happens on `drag_worker` (`drag_worker.wait_idle()` waits for it).
        """
        if phase not in DRAG_PHASES:
            raise ValueError(f"drag phase must be one of {DRAG_PHASES}, not {phase!r}")
        with self._drag_lock:  # not `lock`: this runs on viser's event loop and must not wait for a solver step
            now = self.layout.centres.get(name)
            if now is None:
                return  # removed meanwhile
            d = self._drags.get(name)
            if phase == "update" and d is not None and d.ended:
                return  # a late update of a drag that has ended
            if phase == "start" or d is None:
                d = self._drags[name] = _Drag(now.copy(), client)
            d.ended = phase == "end"
        # Coalesced per object, and an end is never replaced: another object's updates cannot lose this drop.
        self.drag_worker.submit((name, np.asarray(centre, dtype=float), phase), key=name, final=phase == "end")

    def dragging(self) -> bool:
        """Is some object's drag still in progress, or one of its events still waiting to be processed?"""
        with self._drag_lock:
            active = any(not d.ended for d in self._drags.values())
        return active or self.drag_worker.pending() > 0

    def _process_drag(self, item: tuple[str, np.ndarray, str]) -> None:
        name, centre, phase = item
        with self.lock:
            if name not in self.layout.centres:
                return  # removed meanwhile
            # The gizmo moves in the board plane; keep the height of the board the object stands on.
            centre = np.array([centre[0], centre[1], self.layout.centres[name][2]])
            if phase == "end":
                self._drop(name, centre)
                return
            try:
                self.check_pose(name, centre)
                self._place_in_spite(name, centre)
            except SlrsError:
                return  # mid-drag through an impossible pose: keep the last good labels
            self.layout.centres[name] = centre
            self.layout.placement_of[name] = None
            self.listener.labels_changed(self.spite.edge_labels())

    def _drop(self, name: str, centre: np.ndarray) -> None:
        """Release: snap (unless free placement is on), or refuse and put the object back."""
        with self.lock:
            drag = self._drags.get(name)
            origin = drag.origin if drag else self.layout.centres[name]
            p, sc, s = self.layout, self.ws.scene, self.layout.shape_of(name)
            yaw0 = p.yaws.get(name, 0.0)
            target, placement, yaw = centre, None, yaw0
            try:
                self.check_pose(name, centre)  # the pose it was let go at must be possible, snapped or not
                if not self.free_placement:
                    placement = self.nearest_placement(centre, exclude=name)
                    target, yaw = sc.object_centres(s)[placement], sc.placements[placement].yaw
                    p.yaws[name] = yaw  # it stands turned as the placement says
                    try:
                        self.check_pose(name, target)
                    finally:
                        p.yaws[name] = yaw0
                self._place_in_spite(name, target, yaw)
            except SlrsError as e:
                target, yaw, placement = self._way_back(name, origin, yaw0)
                went = "back" if placement is None or np.allclose(target, origin) else \
                    f"to the nearest free placement {sc.placements[placement].name}"
                self.listener.refused("Move refused", f"{e}; {name} goes {went}.", drag.client if drag else None)
                self._place_in_spite(name, target, yaw)
            p.centres[name] = target
            p.yaws[name] = yaw
            p.placement_of[name] = placement if placement is not None else placement_at(sc, target, s)
            self.listener.objects_shown({name: p.pose_of(name)}, None)
            self.refresh_labels()
        self.listener.edited()

    def _way_back(self, name: str, origin: np.ndarray, yaw0: float) -> tuple[np.ndarray, float, int | None]:
        """Where a refused drop goes (centre, yaw, placement): where its drag started if that is still free (another
        tab may have put an object there meanwhile) and on a placement (unless free placement is on), else the
        nearest free placement, else the last pose the drag reached, so two objects never end on one placement."""
        p, sc, s = self.layout, self.ws.scene, self.layout.shape_of(name)
        now = p.centres[name].copy()
        back_at = placement_at(sc, origin, s)
        # Another tab's drag of the same object may have started mid-way through this one: then the origin is
        # between placements, where a drop may not end unless free placement is on.
        if back_at is not None or self.free_placement:
            try:
                self.check_pose(name, origin)
                return origin, yaw0, back_at
            except SlrsError:
                pass
        i = nearest_free_placement(sc, p, origin, name)
        if i is not None:
            return sc.object_centres(s)[i].copy(), sc.placements[i].yaw, i
        return now, yaw0, placement_at(sc, now, s)  # checked when the drag reached it; nothing else is free

    def _place_in_spite(self, name: str, centre: np.ndarray, yaw: float | None = None) -> None:
        # The solver moves SPITE's objects around; set the whole arrangement so SPITE matches the layout.
        sc = self.ws.scene
        moved = self.layout.placed(sc, name, centre, yaw)
        self.spite.set_arrangement({**self.layout.placed_arrangement(sc), name: moved})

    # -- files --------------------------------------------------------------------------------------
    def scene_spec(self) -> SceneSpec:
        """The scene file's spec with the problem as currently edited (objects must stand on placements)."""
        p = self.layout
        pl = self.ws.scene.placements
        at = {n: p.placement_of.get(n) for n in p.names}
        off = [n for n, i in at.items() if i is None]
        if off:
            raise PoseRefused(f"cannot save: {', '.join(off)} stand off the placement grid "
                              "(turn off free placement and drop them on one)")
        spec = self.ws.scene.spec
        colors = self.colors
        goals = [p.goals[n] for n in p.names]
        shape_names = [self.ws.scene.shape_names[p.shape_of(n)] for n in p.names]
        update = {
            "names": list(p.names), "colors": [list(colors[n]) for n in p.names],
            "shapes": None if spec.objects.shapes is None and set(shape_names) <= {"default"} else shape_names,
            "start": [pl[i].name for i in at.values() if i is not None],
            "goal": None if any(g is None for g in goals) else [pl[g].name for g in goals if g is not None]}
        if spec.moveit is not None and spec.moveit.objects:
            # The objects are the planning scene's: the file keeps naming them there, and says only where they are.
            if list(p.names) != list(self.ws.scene.object_names):
                raise PoseRefused("cannot save: this scene's objects come from its MoveIt planning scene "
                                  f"({', '.join(self.ws.scene.object_names)}); put every one of them back")
            del update["names"], update["shapes"]
        return spec.model_copy(update={"objects": spec.objects.model_copy(update=update)})

    def scene_file(self) -> tuple[str, bytes]:
        """(file name, TOML bytes) of the edited scene, for a browser download (read back by slrs.load_scene);
        nothing is written on the server."""
        spec = self.scene_spec()
        return f"{spec.name}.toml", scene_to_toml(spec).encode()
