"""The (s)LRS search tree drawn as a layered tree standing beside the shelf.

Nodes are batched meshes, one per shape (status by colour AND shape: spheres for nodes the search keeps,
cubes for reachability-pruned, diamonds for motion-pruned, crosses for moves sLRS prunes from what SPITE
already knows, cones for perturbations), one instance per node,
clickable; the parent links one line-segments node. What is drawn, labelled and where each node sits is
decided by `slrs_app.model.tree_layout`: this module only draws it.
Recent changes get a yellow halo whose opacity fades over the following steps.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import trimesh
import viser
from slrs_app.model.tree_layout import labelled, layered_layout, node_text, visible_nodes
from slrs_app.views.colors import instance_rgb, line_rgb

from slrs import TreeNode
from slrs.drawing import CANDIDATE, EXPANDED, MOTION_PRUNED, OPEN, PERTURBATION, REACH_PRUNED, SPITE_PRUNED, VALIDATED

STATUS_COLORS: dict[str, tuple[int, int, int]] = {
    OPEN: (160, 160, 160),
    EXPANDED: (60, 120, 220),
    REACH_PRUNED: (235, 140, 30),
    MOTION_PRUNED: (215, 35, 35),
    SPITE_PRUNED: (200, 30, 130),
    CANDIDATE: (160, 80, 210),
    VALIDATED: (40, 170, 70),
    PERTURBATION: (20, 175, 175),
}
LINK_COLOR = (110, 110, 110)
LINK_LINE = line_rgb(LINK_COLOR)
LINK_THICKNESS_PX = 2.0
HALO_COLOR = (255, 205, 0)
FOCUS_COLOR = (20, 20, 20)
MARK_COLOR = (230, 0, 160)  # where two searches part (LRS vs sLRS side by side)
SHAPE_OF: dict[str, str] = {REACH_PRUNED: "cube", MOTION_PRUNED: "diamond", SPITE_PRUNED: "cross",
                            PERTURBATION: "cone"}  # else sphere
SHAPE_TEXT = {"sphere": "sphere", "cube": "cube", "diamond": "diamond", "cross": "cross", "cone": "cone"}
# A label's box in the tree's plane (m) at the default view (labels have a fixed screen size): across and up.
# viser draws a screen-size label 12 CSS px high per unit of font_screen_scale: 1.2 gives 14.4 px, which reads on
# a projector at 1280x720.
LABEL_SCALE = 1.2
TITLE_SCALE = 1.4
LABEL_W, LABEL_H = 0.1, 0.04  # 0.1: one level_step, so a small tree keeps every label; 0.04: a 14 px line


def _octahedron() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float32)
    f = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]],
                 dtype=np.uint32)
    return v * 1.25, f


def _merge(verts: list[np.ndarray], faces: list[np.ndarray], at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Copies of meshes moved to points `at` (n, 3), as one mesh."""
    offsets = np.cumsum([0] + [len(v) for v in verts[:-1]])
    v = np.concatenate([vv + p for vv, p in zip(verts, at)]).astype(np.float32)
    f = np.concatenate([ff + o for ff, o in zip(faces, offsets)]).astype(np.uint32)
    return v, f


def _cross(across: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An X of two bars in the tree's plane (spanned by `across` and the vertical), so it reads as one from
    the initial view."""
    across = np.asarray(across, dtype=float)
    normal = np.cross(across, [0.0, 0.0, 1.0])
    frame = np.column_stack([across, normal / max(np.linalg.norm(normal), 1e-9), [0.0, 0.0, 1.0]])
    verts: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    for angle in (np.pi / 4, -np.pi / 4):
        bar = trimesh.creation.box((2.4, 0.7, 0.55))
        c, s = np.cos(angle), np.sin(angle)
        spin = np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])  # about the plane's normal
        faces.append(np.asarray(bar.faces) + 8 * len(verts))
        verts.append(np.asarray(bar.vertices) @ spin.T @ frame.T)
    return np.vstack(verts).astype(np.float32), np.vstack(faces).astype(np.uint32)


def _shape_meshes(across: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    cube = trimesh.creation.box((1.6, 1.6, 1.6))
    cone = trimesh.creation.cone(radius=1.1, height=2.0)
    cone.apply_translation((0.0, 0.0, -1.0))
    out = {name: (m.vertices.astype(np.float32), m.faces.astype(np.uint32))
           for name, m in (("sphere", sphere), ("cube", cube), ("cone", cone))}
    out["diamond"] = _octahedron()
    out["cross"] = _cross(across)
    return out


class TreeView:
    """The search tree in a vertical plane beside the shelf, growing sideways: the root on the left, each level
    one step further right (along the horizontal unit vector `across`), leaves stacked downwards; a shallow
    tree is centred left to right in its area.

    The plane beside the shelf is tall and narrow on screen and search trees are far wider than deep (every
    expansion fans out into reachability-pruned leaves), so leaves go down the tall side. `origin` is the
    area's top-left corner. Levels are at most `level_step` apart and fit in `width`; leaves are at most
    `leaf_step` apart and fit in `height`. Nodes shrink as the tree grows but never below `min_radius`, so
    they stay clickable.
    """

    def __init__(self, server: viser.ViserServer, origin: Any, across: Any = (0.0, -1.0, 0.0),
                 width: float = 0.45, height: float = 0.9, level_step: float = 0.1, leaf_step: float = 0.08,
                 on_click: Callable[[TreeNode, viser.SceneNodePointerEvent], None] | None = None,
                 max_radius: float = 0.018, min_radius: float = 0.005, prefix: str = "/tree",
                 title: str | None = None, visible: bool = True) -> None:
        self.server = server
        self.prefix = prefix  # scene names: {prefix}/nodes/{shape}, {prefix}/links, {prefix}/labels/{id}, ...
        self._root = server.scene.add_frame(prefix, show_axes=False, visible=visible)
        self.origin = np.asarray(origin, dtype=float)
        self.across = np.asarray(across, dtype=float)
        self.width, self.height = width, height
        self.level_step, self.leaf_step = level_step, leaf_step
        self.max_radius, self.min_radius = max_radius, min_radius
        self.on_click = on_click
        self.nodes: list[TreeNode] = []  # the nodes drawn, by id
        self.all_nodes: list[TreeNode] = []  # every node given to set_nodes
        self.folded: dict[int, int] = {}  # parent id -> pruned leaves collapsed into it
        self.labels: dict[int, str] = {}  # node id -> label text shown
        self.highlight: dict[int, float] = {}
        self.focus: int | None = None
        self.collapse_pruned = False
        self.root: int | None = None  # show only this node's subtree
        self.names: tuple[Sequence[str], Sequence[str]] = ((), ())  # object and placement names for labels
        self.positions = np.zeros((0, 3))
        self.radius = max_radius
        self._shapes = _shape_meshes(self.across)
        self._verts, self._faces = self._shapes["sphere"]
        self._groups: dict[str, tuple[viser.BatchedMeshHandle, list[int]]] = {}  # shape -> (mesh, node rows)
        self._links: viser.LineSegmentsHandle | None = None
        self._halo: viser.BatchedMeshHandle | None = None
        self._focus_mesh: viser.MeshHandle | None = None
        self._label_handles: dict[int, viser.LabelHandle] = {}
        self._frame = server.scene.add_frame(f"{prefix}/nodes", show_axes=False)
        self.mark: tuple[int, str] | None = None  # (node id, text): a node marked with a ring and a caption
        self._mark_handles: list[viser.SceneNodeHandle] = []
        self.title = title
        if title is not None:
            top = self.origin + self.across * (width / 2.0) + [0.0, 0.0, 0.04]  # above the middle of the area
            server.scene.add_label(f"{prefix}/title", title, position=tuple(top), font_screen_scale=TITLE_SCALE,
                                   anchor="bottom-center")
        # Batched meshes (clickable, one instance per node) in the live workbench; merged plain meshes per status
        # in recordings, whose offline player (viser 1.1.1) draws no batched mesh created after recording began.
        self.batched = True
        self._merged: list[viser.MeshHandle] = []

    def layout(self, nodes: Sequence[TreeNode]) -> tuple[np.ndarray, float]:
        """World positions (N, 3) of `nodes` (sorted by id) and the node radius for a tree of this shape."""
        lay = layered_layout(nodes)
        depth = max(float(lay[:, 1].max()), 1.0)
        dx = min(self.level_step, self.width / depth)
        parents = {t.parent for t in nodes}
        gaps = max(sum(t.id not in parents for t in nodes) - 1, 1)
        dz = min(self.leaf_step, self.height / gaps)
        shift = (self.width - depth * dx) / 2.0  # a shallow tree stands in the middle of its area
        pos = (self.origin + np.outer(shift + lay[:, 1] * dx, self.across)
               + np.outer(-lay[:, 0] * gaps * dz, [0.0, 0.0, 1.0]))
        radius = float(np.clip(0.42 * min(dx, dz), self.min_radius, self.max_radius))
        return pos, radius

    def set_nodes(self, nodes: Sequence[TreeNode], highlight: Mapping[int, float] | None = None,
                  focus: int | None = None) -> None:
        """Redraw the whole tree from node snapshots (any order; parents are looked up by id), with recent
        changes (`highlight`: id -> strength in (0, 1]) haloed and `focus` ringed."""
        self.all_nodes = sorted(nodes, key=lambda n: n.id)
        self.highlight = dict(highlight or {})
        self.focus = focus
        self.redraw()

    @property
    def visible(self) -> bool:
        return bool(self._root.visible)

    @visible.setter
    def visible(self, on: bool) -> None:
        self._root.visible = on

    def set_mark(self, mark: tuple[int, str] | None) -> None:
        """Ring node `mark[0]` and add `mark[1]` to its label (while the node is shown); None: no mark."""
        self.mark = mark
        self.redraw()

    def _draw_mark(self) -> None:
        for h in self._mark_handles:
            h.remove()
        self._mark_handles = []
        if self.mark is None:
            return
        p = self.position_of(self.mark[0])
        if p is None:
            return
        self._mark_handles = [self.server.scene.add_mesh_simple(
            f"{self.prefix}/mark", self._verts * 2.4 * self.radius, self._faces, color=MARK_COLOR, wireframe=True,
            position=tuple(p), cast_shadow=False, receive_shadow=False)]

    def set_view(self, collapse_pruned: bool | None = None, root: int | None | bool = False) -> None:
        """Collapse pruned leaves or not; show one node's subtree (`root`), or the whole tree (None)."""
        if collapse_pruned is not None:
            self.collapse_pruned = collapse_pruned
        if root is not False:
            self.root = root
        self.redraw()

    def redraw(self) -> None:
        shown, self.folded = visible_nodes(self.all_nodes, self.collapse_pruned, self.root)
        self.nodes = shown
        n = len(shown)
        with self.server.atomic():
            for mesh, _ in self._groups.values():
                mesh.remove()
            self._groups = {}
            for h in (self._links, self._halo, self._focus_mesh):
                if h is not None:
                    h.remove()
            self._links = self._halo = self._focus_mesh = None
            if n == 0:
                self.positions = np.zeros((0, 3))
                self._set_labels([])
                self._draw_mark()
                return
            pos, self.radius = self.layout(shown)
            self.positions = pos
            rows: dict[str, list[int]] = {}
            for i, t in enumerate(shown):
                rows.setdefault(SHAPE_OF.get(t.status, "sphere"), []).append(i)
            for h in self._merged:
                h.remove()
            self._merged = []
            rgb = instance_rgb(np.array([STATUS_COLORS.get(t.status, (0, 0, 0)) for t in shown]))
            if not self.batched:
                self._draw_merged(shown, pos)
                rows = {}
            for shape, idx in rows.items():
                verts, faces = self._shapes[shape]
                # The radius is baked into the vertices, not sent as per-instance scales: viser 1.1.1's offline
                # player (slrs record) drew no instances of batched meshes that had scales.
                mesh = self.server.scene.add_batched_meshes_simple(
                    f"{self.prefix}/nodes/{shape}", verts * self.radius, faces,
                    batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(idx), 1)),
                    batched_positions=pos[idx].astype(np.float32), batched_colors=rgb[idx],
                    lod="off", cast_shadow=False, receive_shadow=False)
                mesh.on_click(self._click_handler(idx))
                self._groups[shape] = (mesh, idx)
            index = {t.id: i for i, t in enumerate(shown)}
            links = [(index[t.parent], i) for i, t in enumerate(shown) if t.parent in index]
            if links:
                seg = np.stack([pos[[a for a, _ in links]], pos[[b for _, b in links]]], axis=1).astype(np.float32)
                # Per-segment colours, never one colour: in viser 1.1.1's client a single-colour line node
                # turned every other line node's colours grey.
                self._links = self.server.scene.add_line_segments(
                    f"{self.prefix}/links", seg, np.tile(np.array(LINK_LINE, np.uint8), (len(seg), 2, 1)),
                    thickness=LINK_THICKNESS_PX, thickness_units="screen")
            lit = [(index[i], a) for i, a in self.highlight.items() if i in index and a > 0]
            if lit and not self.batched:
                v, f = _merge([self._verts * 1.7 * self.radius] * len(lit), [self._faces] * len(lit),
                              pos[[i for i, _ in lit]])
                self._merged.append(self.server.scene.add_mesh_simple(
                    f"{self.prefix}/halo", v, f, color=HALO_COLOR, opacity=0.35, cast_shadow=False,
                    receive_shadow=False))
            elif lit:
                self._halo = self.server.scene.add_batched_meshes_simple(
                    f"{self.prefix}/halo", self._verts * 1.7 * self.radius, self._faces,
                    batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(lit), 1)),
                    batched_positions=pos[[i for i, _ in lit]].astype(np.float32),
                    batched_colors=instance_rgb(np.array([HALO_COLOR] * len(lit))),
                    batched_opacities=np.array([0.1 + 0.45 * a for _, a in lit], dtype=np.float32),
                    lod="off", cast_shadow=False, receive_shadow=False)
            if self.focus in index:
                self._focus_mesh = self.server.scene.add_mesh_simple(
                    f"{self.prefix}/focus", self._verts * 1.9 * self.radius, self._faces, color=FOCUS_COLOR,
                    wireframe=True, position=tuple(pos[index[self.focus]]), cast_shadow=False, receive_shadow=False)
            self._set_labels(shown)
            self._draw_mark()

    def _draw_merged(self, shown: Sequence[TreeNode], pos: np.ndarray) -> None:
        """One plain mesh per status (its colour and shape), nodes merged into it (recordings)."""
        by_status: dict[str, list[int]] = {}
        for i, t in enumerate(shown):
            by_status.setdefault(str(t.status), []).append(i)
        for status, idx in by_status.items():
            verts, faces = self._shapes[SHAPE_OF.get(status, "sphere")]
            v, f = _merge([verts * self.radius] * len(idx), [faces] * len(idx), pos[idx])
            self._merged.append(self.server.scene.add_mesh_simple(
                f"{self.prefix}/nodes/{status}", v, f, color=STATUS_COLORS.get(status, (0, 0, 0)),
                cast_shadow=False, receive_shadow=False))

    def _set_labels(self, shown: Sequence[TreeNode]) -> None:
        objects, placements = self.names
        want: dict[int, tuple[str, np.ndarray, bool]] = {}
        if shown and objects:
            index = {t.id: i for i, t in enumerate(shown)}
            parents = {t.parent for t in shown}
            ids = labelled(shown, self.focus, self.highlight)
            if self.mark is not None and self.mark[0] in index and self.mark[0] not in ids:
                ids.append(self.mark[0])
            ids = self.uncluttered(shown, ids)
            for i in ids:
                t = shown[index[i]]
                text = node_text(t, objects, placements)
                if self.folded.get(i):
                    text += f" (+{self.folded[i]} pruned)"
                if self.mark is not None and i == self.mark[0]:
                    text += f"  \u25c0 {self.mark[1]}"
                leaf = i not in parents
                p = self.positions[index[i]]
                p = p + self.across * 1.6 * self.radius if leaf else p + np.array([0.0, 0.0, 1.6 * self.radius])
                want[i] = (text, p, leaf)
        for i in list(self._label_handles):
            if i not in want or self.labels.get(i) != want[i][0]:
                self._label_handles.pop(i).remove()
                self.labels.pop(i, None)
        for i, (text, p, leaf) in want.items():
            h = self._label_handles.get(i)
            if h is None:
                self._label_handles[i] = self.server.scene.add_label(
                    f"{self.prefix}/labels/{i}", text, position=tuple(p), font_screen_scale=LABEL_SCALE,
                    anchor="center-left" if leaf else "bottom-center")
                self.labels[i] = text
            else:
                h.position = tuple(p)

    def label_box(self, p: np.ndarray, leaf: bool) -> tuple[float, float, float, float]:
        """(u0, u1, v0, v1): where the label of a node at world position p sits in the tree's plane (u across,
        v up), as drawn: above an inner node, to the right of a leaf."""
        u, v = float(p @ self.across), float(p[2])
        if leaf:
            return u, u + LABEL_W, v - LABEL_H / 2, v + LABEL_H / 2
        return u - LABEL_W / 2, u + LABEL_W / 2, v, v + LABEL_H

    def uncluttered(self, shown: Sequence[TreeNode], ids: Sequence[int]) -> list[int]:
        """The labels of `ids` that can be read: taken in priority order (the focused and marked nodes, the
        root, the focused node's branch and the highlighted nodes, then as given), a label whose box would
        overlap a kept one is dropped. A long chain (a staged plan) then shows every few actions instead of a smear."""
        by_id = {t.id: k for k, t in enumerate(shown)}
        parents = {t.parent for t in shown}
        tier = {i: 2 for i in self.highlight}  # 0: focus and mark, 1: the root, 2: focus branch, highlights
        j = self.focus
        while j is not None and j in by_id:
            tier[j] = 2
            j = shown[by_id[j]].parent
        tier |= {t.id: 1 for t in shown if t.parent is None or t.parent not in by_id}
        tier |= {i: 0 for i in (self.focus, self.mark[0] if self.mark else None) if i is not None}
        kept: list[int] = []
        boxes: list[tuple[float, float, float, float]] = []
        for k in sorted(range(len(ids)), key=lambda k: (tier.get(ids[k], 3), k)):
            i = ids[k]
            b = self.label_box(self.positions[by_id[i]], i not in parents)
            if all(b[1] <= c[0] or c[1] <= b[0] or b[3] <= c[2] or c[3] <= b[2] for c in boxes):
                kept.append(i)
                boxes.append(b)
        return kept

    def _click_handler(self, rows: list[int]) -> Callable[[viser.SceneNodePointerEvent], None]:
        def clicked(event: viser.SceneNodePointerEvent) -> None:
            i = event.instance_index
            if self.on_click is not None and i is not None and 0 <= i < len(rows):
                self.on_click(self.nodes[rows[i]], event)
        return clicked

    def position_of(self, node_id: int) -> np.ndarray | None:
        """Where node `node_id` is drawn (None if it is not shown)."""
        for i, t in enumerate(self.nodes):
            if t.id == node_id:
                return self.positions[i]
        return None

    def colors(self) -> np.ndarray:
        """Current per-node colours (N, 3) as sent, in the order of `nodes` (tests read these)."""
        if not self._groups or not self.nodes:
            return np.zeros((0, 3), np.uint8)
        out = np.zeros((len(self.nodes), 3), np.uint8)
        for mesh, idx in self._groups.values():
            out[idx] = np.asarray(mesh.batched_colors)
        return out

    def shapes(self) -> dict[int, str]:
        """Node id -> the shape it is drawn as."""
        return {self.nodes[i].id: shape for shape, (_, idx) in self._groups.items() for i in idx}
