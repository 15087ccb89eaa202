"""The (s)LRS search tree drawn as a layered tree standing beside the shelf.

Nodes are one batched icosphere mesh (one instance per tree node, coloured by
status, clickable), the parent links one line-segments node. The layout is a
tidy layered one: depth goes down, leaves are spread evenly in DFS order and
each parent sits above the middle of its children, so it stays readable as the
tree grows and is recomputed whole on every refresh (cheap for thousands of nodes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import trimesh
import viser

from slrs.search import CANDIDATE, EXPANDED, MOTION_PRUNED, OPEN, PERTURBATION, REACH_PRUNED, VALIDATED, TreeNode

STATUS_COLORS: dict[str, tuple[int, int, int]] = {
    OPEN: (160, 160, 160),
    EXPANDED: (60, 120, 220),
    REACH_PRUNED: (235, 140, 30),
    MOTION_PRUNED: (215, 35, 35),
    CANDIDATE: (160, 80, 210),
    VALIDATED: (40, 170, 70),
    PERTURBATION: (20, 175, 175),
}
LINK_COLOR = (120, 120, 120)


def layered_layout(nodes: Sequence[TreeNode]) -> np.ndarray:
    """(N, 2) positions in [0, 1] x [0, depth]: x spreads leaves in DFS order, y is the depth."""
    if not nodes:
        return np.zeros((0, 2))
    index = {n.id: i for i, n in enumerate(nodes)}
    children: dict[int, list[int]] = {n.id: [] for n in nodes}
    roots = []
    for n in nodes:
        if n.parent is None or n.parent not in index:
            roots.append(n.id)
        else:
            children[n.parent].append(n.id)
    x = np.zeros(len(nodes))
    next_leaf = 0.0
    # Iterative post-order DFS (trees can be deep enough to worry recursion).
    stack: list[tuple[int, bool]] = [(r, False) for r in reversed(roots)]
    while stack:
        nid, done = stack.pop()
        kids = children[nid]
        if not kids:
            x[index[nid]] = next_leaf
            next_leaf += 1.0
        elif done:
            x[index[nid]] = np.mean([x[index[k]] for k in kids])
        else:
            stack.append((nid, True))
            stack.extend((k, False) for k in reversed(kids))
    x = x / max(next_leaf - 1.0, 1.0)
    depth = np.array([n.depth for n in nodes], dtype=float)
    return np.stack([x, depth], axis=1)


class TreeView:
    """The search tree in a vertical plane: `origin` is the root's world position, leaves spread `width` along
    the horizontal unit vector `across`, depth goes down by `level_height` per level."""

    def __init__(self, server: viser.ViserServer, origin: np.ndarray, across: np.ndarray = (0.0, -1.0, 0.0),
                 width: float = 0.9, level_height: float = 0.1,
                 on_click: Callable[[TreeNode, viser.SceneNodePointerEvent], None] | None = None) -> None:
        self.server = server
        self.origin = np.asarray(origin, dtype=float)
        self.across = np.asarray(across, dtype=float)
        self.width = width
        self.level_height = level_height
        self.on_click = on_click
        self.nodes: list[TreeNode] = []
        self.positions = np.zeros((0, 3))
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        self._verts, self._faces = sphere.vertices.astype(np.float32), sphere.faces.astype(np.uint32)
        self._mesh: viser.BatchedMeshHandle | None = None
        self._links: viser.LineSegmentsHandle | None = None
        self.title = server.scene.add_label("/tree/title", "search tree", position=self.origin + [0.0, 0.0, 0.08],
                                            anchor="bottom-center", visible=False)

    def clear(self) -> None:
        self.set_nodes([])

    def set_nodes(self, nodes: Sequence[TreeNode]) -> None:
        """Redraw the whole tree from node snapshots (any order; parents are looked up by id)."""
        self.nodes = sorted(nodes, key=lambda n: n.id)
        n = len(self.nodes)
        self.title.visible = n > 0
        if n == 0:
            for h in (self._mesh, self._links):
                if h is not None:
                    h.visible = False
            self.positions = np.zeros((0, 3))
            return
        lay = layered_layout(self.nodes)
        pos = (self.origin + (lay[:, :1] - 0.5) * self.width * self.across
               + np.outer(-lay[:, 1] * self.level_height, [0.0, 0.0, 1.0]))
        self.positions = pos
        colors = np.array([STATUS_COLORS.get(t.status, (0, 0, 0)) for t in self.nodes], dtype=np.uint8)
        radius = float(np.clip(0.35 * self.width / max(np.sqrt(n) * 2.0, 1.0), 0.004, 0.02))
        scales = np.full(n, radius, dtype=np.float32)
        with self.server.atomic():
            if self._mesh is not None:
                self._mesh.remove()  # the instance count changed: re-add rather than resize in place
            self._mesh = self.server.scene.add_batched_meshes_simple(
                "/tree/nodes", self._verts, self._faces, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                batched_positions=pos.astype(np.float32), batched_scales=scales, batched_colors=colors, lod="off",
                cast_shadow=False, receive_shadow=False)
            self._mesh.on_click(self._clicked)
            index = {t.id: i for i, t in enumerate(self.nodes)}
            links = [(index[t.parent], i) for i, t in enumerate(self.nodes) if t.parent in index]
            if links:
                seg = np.stack([pos[[a for a, _ in links]], pos[[b for _, b in links]]], axis=1).astype(np.float32)
                if self._links is not None:
                    self._links.remove()
                # Per-segment colours, never one colour: in viser 1.1.1's client a single-colour line node
                # turned every other line node's colours grey.
                self._links = self.server.scene.add_line_segments(
                    "/tree/links", seg, np.tile(np.array(LINK_COLOR, np.uint8), (len(seg), 2, 1)),
                    thickness=1.5, thickness_units="screen")

    def _clicked(self, event: viser.SceneNodePointerEvent) -> None:
        i = event.instance_index
        if self.on_click is not None and i is not None and 0 <= i < len(self.nodes):
            self.on_click(self.nodes[i], event)

    def colors(self) -> np.ndarray:
        """Current per-node colours (N, 3) as sent (tests read these)."""
        return np.zeros((0, 3), np.uint8) if self._mesh is None or not self.nodes else np.asarray(self._mesh.batched_colors)
