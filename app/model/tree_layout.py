"""Which search-tree nodes are drawn, which carry a label, what each label says and where each node sits.

Pure rules over `TreeNode` snapshots (no viser): the tree view draws what these decide, and tests check them
without a browser. The layout is a tidy layered one: depth goes sideways, leaves are spread evenly in DFS order
and each parent sits level with the middle of its children, recomputed whole on every refresh (cheap for
thousands of nodes). Only a bounded number of nodes carry a text label: all of them in a small tree; else the
focused branch, the recent changes and the nodes on candidate plans.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from slrs import TreeNode
from slrs.drawing import CANDIDATE, MOTION_PRUNED, PERTURBATION, REACH_PRUNED, SPITE_PRUNED, VALIDATED

PRUNED = (REACH_PRUNED, MOTION_PRUNED, SPITE_PRUNED)
ALL_LABELS_UP_TO = 30  # a tree this small labels every node
MAX_LABELS = 40


def node_text(n: TreeNode, objects: Sequence[str], placements: Sequence[str]) -> str:
    """A node's label: the action into it ('red r0c1>r2c4'; 'start' for the root)."""
    if n.moved is None or n.from_p is None or n.to_p is None:
        return "start"
    return f"{objects[n.moved]} {placements[n.from_p]}\u2192{placements[n.to_p]}"


def visible_nodes(nodes: Sequence[TreeNode], collapse_pruned: bool = False, root: int | None = None
                  ) -> tuple[list[TreeNode], dict[int, int]]:
    """The nodes to draw (by id) and, per parent, how many pruned leaves were folded into it.

    `root`: only that node's subtree (ignored if it is not in the tree). With `collapse_pruned`, pruned
    nodes without children are left out and counted on their parent."""
    by_id = {n.id: n for n in nodes}
    children: dict[int, list[int]] = {}
    for n in nodes:
        if n.parent is not None:
            children.setdefault(n.parent, []).append(n.id)
    keep = sorted(by_id)
    if root is not None and root in by_id:
        keep, stack = [], [root]
        while stack:
            i = stack.pop()
            keep.append(i)
            stack.extend(children.get(i, ()))
        keep.sort()
    folded: dict[int, int] = {}
    if collapse_pruned:
        kept = []
        for i in keep:
            n = by_id[i]
            if n.status in PRUNED and not children.get(i) and n.parent is not None and i != root:
                folded[n.parent] = folded.get(n.parent, 0) + 1
            else:
                kept.append(i)
        keep = kept
    shown = [by_id[i] for i in keep]
    if root is not None and root in by_id:
        shown = [n if n.id != root else replace(n, parent=None) for n in shown]
    return shown, folded


def labelled(nodes: Sequence[TreeNode], focus: int | None, highlight: Mapping[int, float],
             max_labels: int = MAX_LABELS) -> list[int]:
    """Ids of the nodes that get a text label: every one in a small tree; else the focused node's branch,
    the highlighted (recent) nodes, the nodes on candidate plans and validated ones, up to `max_labels`."""
    if len(nodes) <= ALL_LABELS_UP_TO:
        return [n.id for n in nodes]
    by_id = {n.id: n for n in nodes}
    out: dict[int, None] = {}
    i = focus
    while i is not None and i in by_id:
        out[i] = None
        i = by_id[i].parent
    for i in sorted(highlight, key=lambda j: -highlight[j]):
        if i in by_id:
            out[i] = None
    for n in nodes:
        if n.status in (CANDIDATE, VALIDATED, PERTURBATION):
            out[n.id] = None
    return list(out)[:max_labels]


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
