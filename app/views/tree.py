"""The (s)LRS search tree drawn as a layered tree standing beside the shelf.

Nodes are one batched icosphere mesh (one instance per tree node, coloured by
status, clickable), the parent links one line-segments node. The layout is a
tidy layered one: depth goes sideways, leaves are spread evenly in DFS order and
each parent sits level with the middle of its children, so it stays readable as the
tree grows and is recomputed whole on every refresh (cheap for thousands of nodes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import trimesh
import viser
from slrs_app.views.colors import instance_rgb, line_rgb

from slrs import (
    CANDIDATE,
    EXPANDED,
    MOTION_PRUNED,
    OPEN,
    PERTURBATION,
    REACH_PRUNED,
    VALIDATED,
    TreeNode,
)

STATUS_COLORS: dict[str, tuple[int, int, int]] = {
    OPEN: (160, 160, 160),
    EXPANDED: (60, 120, 220),
    REACH_PRUNED: (235, 140, 30),
    MOTION_PRUNED: (215, 35, 35),
    CANDIDATE: (160, 80, 210),
    VALIDATED: (40, 170, 70),
    PERTURBATION: (20, 175, 175),
}
LINK_COLOR = (110, 110, 110)
LINK_LINE = line_rgb(LINK_COLOR)
LINK_THICKNESS_PX = 2.0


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
                 max_radius: float = 0.018, min_radius: float = 0.005) -> None:
        self.server = server
        self.origin = np.asarray(origin, dtype=float)
        self.across = np.asarray(across, dtype=float)
        self.width, self.height = width, height
        self.level_step, self.leaf_step = level_step, leaf_step
        self.max_radius, self.min_radius = max_radius, min_radius
        self.on_click = on_click
        self.nodes: list[TreeNode] = []
        self.positions = np.zeros((0, 3))
        self.radius = max_radius
        sphere = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        self._verts, self._faces = sphere.vertices.astype(np.float32), sphere.faces.astype(np.uint32)
        self._mesh: viser.BatchedMeshHandle | None = None
        self._links: viser.LineSegmentsHandle | None = None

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

    def set_nodes(self, nodes: Sequence[TreeNode]) -> None:
        """Redraw the whole tree from node snapshots (any order; parents are looked up by id)."""
        self.nodes = sorted(nodes, key=lambda n: n.id)
        n = len(self.nodes)
        if n == 0:
            for h in (self._mesh, self._links):
                if h is not None:
                    h.visible = False
            self.positions = np.zeros((0, 3))
            return
        pos, self.radius = self.layout(self.nodes)
        self.positions = pos
        colors = instance_rgb(np.array([STATUS_COLORS.get(t.status, (0, 0, 0)) for t in self.nodes]))
        scales = np.full(n, self.radius, dtype=np.float32)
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
            if self._links is not None:
                self._links.remove()
                self._links = None
            if links:
                seg = np.stack([pos[[a for a, _ in links]], pos[[b for _, b in links]]], axis=1).astype(np.float32)
                # Per-segment colours, never one colour: in viser 1.1.1's client a single-colour line node
                # turned every other line node's colours grey.
                self._links = self.server.scene.add_line_segments(
                    "/tree/links", seg, np.tile(np.array(LINK_LINE, np.uint8), (len(seg), 2, 1)),
                    thickness=LINK_THICKNESS_PX, thickness_units="screen")

    def _clicked(self, event: viser.SceneNodePointerEvent) -> None:
        i = event.instance_index
        if self.on_click is not None and i is not None and 0 <= i < len(self.nodes):
            self.on_click(self.nodes[i], event)

    def colors(self) -> np.ndarray:
        """Current per-node colours (N, 3) as sent (tests read these)."""
        if self._mesh is None or not self.nodes:
            return np.zeros((0, 3), np.uint8)
        return np.asarray(self._mesh.batched_colors)
