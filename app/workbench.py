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
from slrs_app.model.editor import Editor, EditorListener
from slrs_app.model.replay import Replay
from slrs_app.model.session import SolverSession
from slrs_app.panels.replay import build_replay_tab, follow_frame, refresh_replay_tab
from slrs_app.panels.roadmap import (
    apply_toggles,
    build_roadmap_tab,
    refresh_roadmap_tab,
)
from slrs_app.panels.scene import build_scene_tab, refresh_scene_tab
from slrs_app.panels.solver import build_solver_tab, refresh_solver_tab
from slrs_app.panels.timeline import follow_step, on_node_clicked
from slrs_app.views.camera import frame_view, tree_frame
from slrs_app.views.roadmap import RoadmapView
from slrs_app.views.scene import SceneView
from slrs_app.views.tree import TreeView

from slrs import (
    ProgressFn,
    Scene,
    Solved,
    Spite,
    TreeNode,
    Weighted,
    Workspace,
    load_workspace,
    no_progress,
)

MESSAGES_KEPT = 50


class Workbench(EditorListener):
    """The editor, solver session and replay of one workspace, drawn and controlled on `server`."""

    def __init__(self, server: viser.ViserServer, ws: Workspace, spite: Spite | None = None,
                 progress: ProgressFn = no_progress) -> None:
        self.server = server
        server.gui.set_panel_label("slrs workbench")
        self.messages: list[tuple[str, str]] = []  # recent notifications (title, body), newest last
        self.editor = Editor(ws, spite if spite is not None else Spite.build(ws, progress=progress))
        self.session = SolverSession(self.editor)
        self.replay = Replay(self.editor, self._show_frame)
        self.clicked_node: int | None = None  # the tree node last clicked (its subtree can be shown)
        self.shown_step = -1  # the timeline step the views show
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
        self.session.listeners.append(self._on_session)
        self.replay.on_frame.append(lambda k: follow_frame(self.replay_tab, k))
        self.editor.listener = self
        self.objects_reset()
        self.editor.refresh_labels()
        self._on_session()

    def _build_views(self, ws: Workspace) -> None:
        """Fresh views of workspace `ws`, replacing whatever the scene showed."""
        self.server.scene.reset()
        frame_view(self.server, ws)
        self.scene_view = SceneView(self.server, ws, self._on_marker_click)
        self.roadmap_view = RoadmapView(self.server, ws)
        self.tree_view = TreeView(self.server, on_click=self._on_tree_click, **tree_frame(ws))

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
        self.roadmap_view.set_labels(labels)

    def labels_refreshed(self, labels: np.ndarray, best_path: np.ndarray | None) -> None:
        self.roadmap_view.set_labels(labels)
        self.roadmap_view.show_path(best_path)
        refresh_roadmap_tab(self.roadmap_tab, self)
        refresh_scene_tab(self.scene_tab, self)

    def edited(self) -> None:
        """The search and any plan belong to the old problem: drop them (and keep the Roadmap tab's toggles)."""
        self.replay.load(None)
        self.session.reset()
        apply_toggles(self.roadmap_tab, self)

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

    def _show_frame(self, q: np.ndarray, poses: dict[str, np.ndarray]) -> None:
        with self.server.atomic():
            self.scene_view.set_robot(q)
            self.objects_shown(poses, None)
