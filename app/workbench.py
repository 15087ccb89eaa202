"""The workbench's composition root: the model (editor, solver session, replay), the views and the panel tabs
on one viser server, wired together.

The rules live in slrs_app.model (no viser), the drawing in slrs_app.views, the
controls in slrs_app.panels; this class only passes changes between them. All
scene state is server-scoped, so every open tab sees (and edits) the same scene.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import viser
from slrs_app.follow import STEP, Followers
from slrs_app.model.access import Access
from slrs_app.model.compare import ALGORITHMS, PairedRun
from slrs_app.model.debounce import Debounce
from slrs_app.model.editor import Editor, EditorListener
from slrs_app.model.lessons import StopState
from slrs_app.model.picking import pick_segment
from slrs_app.model.replay import Replay, tool_segments
from slrs_app.model.session import SolverSession
from slrs_app.panels.common import run_on_every_page
from slrs_app.panels.compare import NAMES, follow_compare
from slrs_app.panels.lessons import build_lessons_tab
from slrs_app.panels.replay import build_replay_tab, follow_frame, refresh_replay_tab
from slrs_app.panels.roadmap import (
    apply_toggles,
    build_roadmap_tab,
    refresh_lod_note,
    refresh_roadmap_tab,
    sweep_markdown,
)
from slrs_app.panels.scene import build_scene_tab, refresh_scene_tab
from slrs_app.panels.solver import build_solver_tab, refresh_solver_tab
from slrs_app.panels.timeline import follow_step, on_node_clicked
from slrs_app.views.camera import compare_frames, frame_view, tree_frame
from slrs_app.views.roadmap import RoadmapView
from slrs_app.views.scene import SceneView
from slrs_app.views.sweep import SweepView
from slrs_app.views.tree import TreeView

from slrs import ProgressFn, Scene, Solved, Spite, TreeNode, Weighted, Workspace, load_workspace, no_progress
from slrs.drawing import blocked_edges, edge_sweep

MESSAGES_KEPT = 50
# viser's page opens with a "Software WebGL rendering detected" notice over the top left of the view, where the
# search tree is, until it is closed by hand; the workbench is written for software rendering (fast lights,
# collision meshes, a bounded roadmap), so the page closes the notice as soon as it shows.
CLOSE_SOFTWARE_NOTICE_JS = """(() => { if (window.__slrsNotice) return; window.__slrsNotice = true;
  const close = () => { for (const el of document.querySelectorAll('.mantine-Notification-root, [role=alert]')) {
      if (el.textContent.includes('Software WebGL rendering detected')) {
        const b = el.querySelector('button'); if (b) b.click(); else el.remove(); return true; } } return false; };
  if (close()) return; const obs = new MutationObserver(() => { if (close()) obs.disconnect(); });
  obs.observe(document.body, {childList: true, subtree: true}); setTimeout(() => obs.disconnect(), 120000); })();"""
SETTLE_S = 0.3  # s after the last edit (and no drag in progress) that the objects' poses are sent again


class Workbench(EditorListener):
    """The editor, solver session and replay of one workspace, drawn and controlled on `server`."""

    def __init__(self, server: viser.ViserServer, ws: Workspace, spite: Spite | None = None,
                 progress: ProgressFn = no_progress, access: Access | None = None, all_edges: bool = False,
                 lesson_captions: bool = False) -> None:
        self.server = server
        self.all_edges = all_edges  # the roadmap draws every edge, not only what the step is about (a toggle)
        self.lesson_captions = lesson_captions  # a lesson's captions drawn in the scene too (recordings: no panel)
        # The pages by role; panels publish what viewers should follow (the step here, a lesson stop, ...).
        self.followers = Followers(server, access)
        run_on_every_page(server, CLOSE_SOFTWARE_NOTICE_JS)
        server.gui.set_panel_label("slrs workbench")
        self.messages: list[tuple[str, str]] = []  # recent notifications (title, body), newest last
        self.editor = Editor(ws, spite if spite is not None else Spite.build(ws, progress=progress))
        self.session = SolverSession(self.editor)
        # Once the drags stop: every tab gets every object's pose again (SceneView.resend_objects says why).
        self.settle = Debounce(self._resend_objects, SETTLE_S, ready=lambda: not self.editor.dragging(),
                               name="slrs-settle")
        self.replay = Replay(self.editor, self._show_frame)
        self.clicked_node: int | None = None  # the tree node last clicked (its subtree can be shown)
        self.shown_step = -1  # the timeline step the views show
        self.inspected: list[int] = []  # roadmap edges whose swept volumes are drawn
        self._pick_callback: object | None = None
        self.paired: PairedRun | None = None  # LRS and sLRS recorded on the same problem and seed
        self.compare_step = 0  # the shared step both compared trees show
        self.side_by_side = False  # the two compared trees are drawn instead of the solver's tree
        self.edits = 0  # bumped on every edit of the problem (a comparison of an older problem is dropped)
        self._build_views(ws)
        gui = server.gui
        gui.configure_theme(control_width="large", dark_mode=False)
        tabs = gui.add_tab_group()
        with tabs.add_tab("Scene", icon=viser.Icon.BOX):
            self.scene_tab = build_scene_tab(gui, self)
        with tabs.add_tab("Roadmap", icon=viser.Icon.ROUTE):
            self.roadmap_tab = build_roadmap_tab(gui, self)
        with tabs.add_tab("Solver", icon=viser.Icon.BINARY_TREE):
            self.solver_tab = build_solver_tab(gui, self)
        with tabs.add_tab("Replay", icon=viser.Icon.PLAYER_PLAY):
            self.replay_tab = build_replay_tab(gui, self)
        with tabs.add_tab("Lessons", icon=viser.Icon.SCHOOL):
            self.lessons_tab = build_lessons_tab(gui, self)
        self.session.listeners.append(self._on_session)
        self.replay.on_frame.append(lambda k: follow_frame(self.replay_tab, k))
        self.editor.listener = self
        self.objects_reset()
        self.editor.refresh_labels()
        self._on_session()

    def _build_views(self, ws: Workspace) -> None:
        """Fresh views of workspace `ws`, replacing whatever the scene showed."""
        old: SceneView | None = getattr(self, "scene_view", None)
        fast = old is not None and old.fast
        self.server.scene.reset()
        frame_view(self.server, ws)
        self.scene_view = SceneView(self.server, ws, self._on_marker_click)
        self.roadmap_view = RoadmapView(self.server, ws)
        rv = self.roadmap_view
        tab = getattr(self, "roadmap_tab", None)  # the Roadmap tab's toggle, once it exists
        rv.all_edges = bool(tab.all_edges.value) if tab is not None and tab.all_edges is not None else self.all_edges
        if fast or (rv.max_drawn is not None and rv.segment_count > rv.max_drawn):  # a dense roadmap: fast lights too
            self.scene_view.set_fast_rendering(True)
        self.tree_view = TreeView(self.server, on_click=self._on_tree_click, **tree_frame(ws))
        self.sweep_view = SweepView(self.server)
        self.inspected = []
        self.compare_views = {alg: TreeView(self.server, on_click=self._on_compare_click, prefix=f"/compare/{alg}",
                                            title=NAMES[alg], visible=False, **frame)
                              for alg, frame in zip(ALGORITHMS, compare_frames(ws))}

    def load(self, scene: Scene, client: viser.ClientHandle | None = None) -> None:
        """Show another scene (a bundled one or an upload), building its roadmap if needed, with progress shown."""
        targets = [client] if client is not None else list(self.server.get_clients().values())
        notes = [c.add_notification("Loading scene", scene.name, loading=True, with_close_button=False)
                 for c in targets]

        def progress(stage: str, done: int, total: int) -> None:
            for n in notes:
                n.body = f"{stage}: {done}/{total}"

        try:
            ws = load_workspace(scene, progress=progress)
            spite = Spite.build(ws, progress=progress)
            with self.editor.lock:
                kept = self.editor.snapshot()
                try:
                    self._build_views(ws)
                    self.editor.use(ws, spite)
                except Exception:  # any failure past this point: every tab gets the old scene back, as edited
                    self._build_views(kept[0])
                    self.editor.restore(kept)
                    raise
        finally:
            for n in notes:
                n.remove()
        self.edited()

    def lesson_state(self) -> StopState | None:
        """The lesson stop shown, as plain data (None: no lesson open), for whoever follows this workbench."""
        return self.lessons_tab.state

    def preview_node(self, node: TreeNode) -> None:
        """Show a search-tree node's arrangement on the shelf, with SPITE's labels for it (the problem is kept)."""
        solver = self.session.solver
        if solver is not None:
            self.editor.preview(solver.problem, node)

    def notify(self, title: str, body: str, client: viser.ClientHandle | None = None,
               color: Literal["red"] | None = None) -> None:
        """A notification to `client`, or to every connected tab when the action had no client."""
        self.messages.append((title, body))
        del self.messages[:-MESSAGES_KEPT]
        clients = [client] if client is not None else list(self.server.get_clients().values())
        for c in clients:
            c.add_notification(title, body, auto_close_seconds=6.0, color=color)

    # -- scene input -> model ---------------------------------------------------------------------
    def _on_drag(self, name: str, event: viser.TransformControlsEvent) -> None:
        self.editor.drag(name, np.array(event.target.position, dtype=float), event.phase, event.client)

    def _on_marker_click(self, event: viser.SceneNodePointerEvent) -> None:
        if event.instance_index is not None:
            self.editor.click_placement(int(event.instance_index), event.client)

    def _on_tree_click(self, node: TreeNode, event: viser.SceneNodePointerEvent) -> None:
        self.clicked_node = node.id
        self.preview_node(node)
        tab = self.solver_tab.timeline
        if tab is not None:
            on_node_clicked(tab, node, self.session.timeline)

    # -- model -> views and panels (EditorListener) ---------------------------------------------
    def objects_reset(self) -> None:
        e = self.editor
        self.scene_view.set_objects(e.layout.poses(), e.goal_centres(), e.colors, self._on_drag, e.shapes())
        self.scene_view.show_goal_markers(e.goal_placements())

    def goal_set(self, name: str) -> None:
        self.scene_view.set_goal(name, self.editor.goal_centres()[name])
        self.scene_view.show_goal_markers(self.editor.goal_placements())

    def objects_shown(self, poses: dict[str, np.ndarray], robot: np.ndarray | None) -> None:
        with self.server.atomic():
            for name, c in poses.items():
                if name in self.scene_view.controls:
                    self.scene_view.move_object(name, c)
        if robot is not None:
            self.scene_view.set_robot(robot)

    def labels_changed(self, labels: np.ndarray) -> None:
        self._only_rows()
        self.roadmap_view.set_labels(labels)
        if getattr(self, "roadmap_tab", None) is not None:
            refresh_lod_note(self.roadmap_tab, self)

    def labels_refreshed(self, labels: np.ndarray, best_path: np.ndarray | None) -> None:
        self._only_rows()
        self.roadmap_view.set_labels(labels)
        self.roadmap_view.show_path(best_path)
        refresh_roadmap_tab(self.roadmap_tab, self)
        refresh_lod_note(self.roadmap_tab, self)
        refresh_scene_tab(self.scene_tab, self)

    def edited(self) -> None:
        """The search and any plan belong to the old problem: drop them (and keep the Roadmap tab's toggles)."""
        self.replay.load(None)
        self.session.reset()
        apply_toggles(self.roadmap_tab, self)
        self.edits += 1
        self.settle.poke()
        if self.paired is not None:
            self.set_paired(None)

    def _resend_objects(self) -> None:
        if not self.server.get_clients():
            return  # no tab to repair (a tab that connects later gets every pose anyway), or the server stopped
        with self.editor.lock:
            self.scene_view.resend_objects()

    def refused(self, title: str, body: str, client: object | None) -> None:
        self.notify(title, body, client, color="red")  # type: ignore[arg-type]

    # -- session and replay -> views and panels -----------------------------------------------------
    def _on_session(self) -> None:
        """After a solver step, a scrub or a reset: redraw the tree and SPITE's labels at the step shown, load a
        new plan into the replay."""
        s = self.session
        self.show_step(s.current_step() if s.cursor is not None else None, preview=not s.running)
        solved = s.result.plan if isinstance(s.result, Solved) else None
        new_plan = solved is not None and self.replay.plan is not solved
        if new_plan or (solved is None and self.replay.plan is not None):
            self.replay.load(solved)
            self.show_plan_paths(self.plan_paths_shown)
        refresh_solver_tab(self.solver_tab, s)
        refresh_replay_tab(self.replay_tab, self.replay, new_plan)

    def show_step(self, k: int | None, preview: bool = True) -> None:
        """Show timeline step k (None: the newest, following the run): the tree as it stood then, with that
        step's changes haloed; and with `preview`, the arrangement the step is about on the shelf, SPITE's
        labels for it, the arm where it stands there and, for a weighing, the transfer path weighed."""
        s = self.session
        with self.editor.lock:
            if k is not None:
                s.scrub(k)
            tl = s.timeline
            k = s.current_step()
            self.shown_step = k
            self.followers.publish(STEP, k)
            if self.solver_tab.timeline is not None:
                follow_step(self.solver_tab.timeline, tl, k)
            if tl is None or k < 0 or s.solver is None:
                self.tree_view.names = ((), ())
                self.tree_view.set_nodes([])
                return
            ctx = tl.ctx
            self.tree_view.names = (ctx.objects, ctx.placements)
            step = tl.steps[k]
            self.tree_view.set_nodes(tl.nodes_at(k), tl.highlight(k), step.focus)
            node = tl.node_at(k, step.shown)
            if preview and node is not None:
                self.editor.preview(s.solver.problem, node)
                self.scene_view.set_robot(tl.robot_at(k, self.editor.ws.home))
            else:
                self.roadmap_view.set_labels(self.editor.spite.edge_labels())
            path = s.weighted_path(step.event if isinstance(step.event, Weighted) else None)
            if path is not None:
                self.roadmap_view.show_path(path)

    # -- LRS and sLRS side by side ------------------------------------------------------------------------
    def set_paired(self, run: PairedRun | None) -> None:
        """A new recorded pair of runs (shown side by side from its first step), or none (the solver's tree)."""
        self.paired = run
        self.compare_step = 0
        self.set_side_by_side(run is not None)

    def set_side_by_side(self, on: bool) -> None:
        """Draw the two compared trees in place of the solver's tree (only with a recorded pair)."""
        self.side_by_side = bool(on) and self.paired is not None
        with self.server.atomic():
            self.tree_view.visible = not self.side_by_side
            for v in self.compare_views.values():
                v.visible = self.side_by_side
        self.show_compare(self.compare_step)

    def show_compare(self, k: int) -> None:
        """Both compared trees at shared step k (clamped): each run's tree as it stood after its step k (a run
        that ended earlier stays on its last step), recent changes haloed, and from the step where the searches
        first part on, that step's node ringed in magenta in both trees."""
        run = self.paired
        k = 0 if run is None else max(0, min(int(k), len(run) - 1))
        self.compare_step = k
        tab = self.solver_tab.compare if hasattr(self, "solver_tab") else None
        if tab is not None:
            follow_compare(tab, run, k, self.side_by_side)
        if run is None:
            for v in self.compare_views.values():
                v.mark = None
                v.set_nodes([])
            return
        d = run.divergence
        with self.server.atomic():
            for alg, view in self.compare_views.items():
                tl = run.timelines[alg]
                j = run.step_index(alg, k)
                step = tl.steps[j]
                view.names = (tl.ctx.objects, tl.ctx.placements)
                part = tl.steps[d].focus if d is not None and d < len(tl) and k >= d else None
                view.mark = None if part is None or d is None else (part, f"the searches part here (step {d + 1})")
                view.set_nodes(tl.nodes_at(j), tl.highlight(j), step.focus)

    def _on_compare_click(self, node: TreeNode, event: viser.SceneNodePointerEvent) -> None:
        if self.paired is not None:
            self.editor.preview(self.paired.problem, node)

    # -- SPITE made visible: swept volumes of picked edges ----------------------------------------------
    def _carrying(self) -> bool:
        box = self.roadmap_tab.carrying
        tl, k = self.replay.timeline, self.replay.frame
        in_transfer = tl is not None and self.replay.playing is False and 0 <= k < len(tl) and tl.held[k] >= 0
        return bool(box is not None and box.value) or bool(in_transfer)

    def inspect_edges(self, edges: list[int], picked: bool = False) -> list[str]:
        """Draw the swept boxes of roadmap `edges` (red where an object meets them) and say, per edge, which
        object makes it UNKNOWN. `picked`: one edge picked with the pointer (its path is drawn thick)."""
        carrying = self._carrying()
        with self.editor.lock:
            sweeps = [edge_sweep(self.editor.spite, int(e), carrying) for e in edges]
        segs = None
        if picked and edges:
            rv = self.roadmap_view
            segs = rv.points[rv.owner == edges[0]]
        self.inspected = [int(e) for e in edges]
        self.sweep_view.show(sweeps, segs, carrying)
        lines = [s.describe(carrying) for s in sweeps]
        if self.roadmap_tab.sweep_md is not None:
            self.roadmap_tab.sweep_md.content = sweep_markdown(lines)
        return lines

    def reinspect(self) -> None:
        if self.inspected:
            self.inspect_edges(self.inspected, picked=len(self.inspected) == 1)

    def inspect_best_path(self, client: viser.ClientHandle | None = None) -> None:
        """Inspect every edge of the best path shown (the selected object's, or the transfer path weighed)."""
        path = self.roadmap_view.path_edges
        if path is None or len(path) == 0:
            self.notify("No best path", "select an object with a goal (Scene tab) first", client)
            return
        self.inspect_edges([int(e) for e in path])

    def clear_inspection(self) -> None:
        self.inspected = []
        self.sweep_view.clear()
        if self.roadmap_tab.sweep_md is not None:
            self.roadmap_tab.sweep_md.content = sweep_markdown([])

    def pick_edge(self, origin: np.ndarray, direction: np.ndarray) -> int | None:
        """The drawn roadmap edge (row) the pointer's ray picks, inspected; None if the ray passes none."""
        rv = self.roadmap_view
        rows = rv.drawn_rows() if rv.edges.visible else np.zeros(0, np.int64)
        i = pick_segment(np.asarray(origin, float), np.asarray(direction, float), rv.points[rows])
        if i is None:
            return None
        edge = int(rv.owner[rows[i]])
        self.inspect_edges([edge], picked=True)
        return edge

    def set_edge_picking(self, on: bool) -> None:
        """Scene clicks pick edges (viser reports no clicks on line segments, so the click's ray is used)."""
        scene = self.server.scene
        if on and self._pick_callback is None:
            @scene.on_click()
            def picked(event: viser.SceneClickEvent) -> None:
                self.pick_edge(np.asarray(event.ray_origin), np.asarray(event.ray_direction))
            self._pick_callback = picked
        elif not on and self._pick_callback is not None:
            scene.remove_click_callback(self._pick_callback)  # type: ignore[arg-type]
            self._pick_callback = None

    def _only_rows(self) -> None:
        tab = getattr(self, "roadmap_tab", None)  # labels arrive while the tabs are being built, too
        box, name = (None if tab is None else tab.only_blocked), self.editor.selected
        known = name is not None and name in self.editor.spite.objects
        on = box is not None and box.value and known
        rv = self.roadmap_view
        rv.only = blocked_edges(self.editor.spite, name, self._carrying()) if on and name is not None else None
        # Level of detail (a roadmap too dense to draw whole): the selected object's edges first, then those near it.
        dense = rv.max_drawn is not None and rv.segment_count > rv.max_drawn
        centre = self.editor.layout.centres.get(name) if name is not None else None
        rv.focus = None if not dense or centre is None else np.asarray(centre, float)
        if not (dense and known) or name is None:
            rv.first = None
        else:
            rv.first = rv.only if rv.only is not None else blocked_edges(self.editor.spite, name, self._carrying())

    def set_max_drawn(self, segments: int | None) -> None:
        """The level of detail's budget: draw at most this many gripper-path segments (None: every edge)."""
        with self.editor.lock:
            self.roadmap_view.max_drawn = segments
            self._only_rows()
            self.roadmap_view.set_labels(self.roadmap_view.labels)
        refresh_lod_note(self.roadmap_tab, self)

    def update_only_blocked(self) -> None:
        """Draw only the edges the selected object makes UNKNOWN (or every edge again)."""
        with self.editor.lock:
            self._only_rows()
            self.roadmap_view.set_only(self.roadmap_view.only)

    plan_paths_shown = False  # the replay's tool paths, raw and post-processed, are drawn

    def show_plan_paths(self, show: bool) -> None:
        """Draw (or hide) the tool's path along the replayed plan's raw roadmap motions (red) and along the
        post-processed motions it runs (green)."""
        self.plan_paths_shown = show
        plan = self.replay.plan
        for name, raw, rgb in (("raw_path", True, (220, 40, 40)), ("path", False, (30, 160, 60))):
            segs = tool_segments(self.editor.ws, plan, raw) if show and plan is not None else np.zeros((0, 2, 3))
            if len(segs):
                colors = np.tile(np.array(rgb, np.uint8), (len(segs), 2, 1))
                self.server.scene.add_line_segments(f"/replay/{name}", segs.astype(np.float32), colors,
                                                    thickness=3.0, thickness_units="screen")
            else:
                self.server.scene.remove_by_name(f"/replay/{name}")

    def _show_frame(self, q: np.ndarray, poses: dict[str, np.ndarray]) -> None:
        with self.server.atomic():
            self.scene_view.set_robot(q)
            self.objects_shown(poses, None)
