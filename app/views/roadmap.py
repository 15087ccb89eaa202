"""The roadmap drawn as the gripper's paths, coloured by SPITE label, plus the highlighted best path.

Each roadmap edge becomes a few line segments through the tool point of evenly
spaced intermediates (the C-space edge is a straight line, so sampling it at
even parameters is the same as subsampling its intermediates). All edges live
in ONE line-segments node because viser rebuilds a node's whole geometry on
any change; the best path is a second, tiny node so highlighting it is cheap.

Level of detail: a dense roadmap (100k edges make 400k segments) would drop a
software-rendered page well below 20 frames per second, so at most `max_drawn`
segments are drawn, edges chosen by relevance: first the edges the selected
object blocks, then invalid, unknown and valid ones (the labels shown), within
each the ones nearest the selected object (else an even sample of the roadmap).
`lod_note()` says how many are drawn of how many.
"""

from __future__ import annotations

import numpy as np
import viser
from slrs_app.views.colors import line_rgb, shown_unlit

from slrs import INVALID, UNKNOWN, VALID, Workspace
from slrs.drawing import interpolate_many

# The colours the edges should show as (sRGB); LINE_COLORS is what gets sent so that they do (see colors.py).
LABEL_COLORS: dict[int, tuple[int, int, int]] = {
    VALID: (150, 205, 160),  # light, so the thousands of free edges recede behind the interesting ones
    UNKNOWN: (240, 160, 70),  # a light orange: the bundles round the objects must not hide them
    INVALID: (220, 30, 30),
}
LABEL_NAMES: dict[int, str] = {VALID: "valid", UNKNOWN: "unknown", INVALID: "invalid"}
BEST_PATH_COLOR = (30, 150, 235)
LINE_COLORS: dict[int, tuple[int, int, int]] = {k: line_rgb(v) for k, v in LABEL_COLORS.items()}
BEST_PATH_LINE = line_rgb(BEST_PATH_COLOR)
# What the legend shows: the colour the sent value really renders as (bright colours are only approached).
SHOWN_COLORS: dict[int, tuple[int, int, int]] = {k: shown_unlit(v) for k, v in LINE_COLORS.items()}
BEST_PATH_SHOWN = shown_unlit(BEST_PATH_LINE)
EDGE_THICKNESS_PX = 1.0  # thin enough that the shelf and the objects show through a bundle of edges
BEST_PATH_THICKNESS_PX = 4.0
MAX_SEGMENTS_PER_EDGE = 4
MAX_DRAWN_SEGMENTS = 40_000  # level of detail (benchmarks/workbench.py measures frames per second with it on/off)
LOD_TIER = {INVALID: 1, UNKNOWN: 2, VALID: 3}  # drawn first: lower tiers (tier 0: the selected object's edges)
LOD_FOCUS_CELL = 0.02  # m: the nearest-first order is re-sorted when the focus moves to another cell this big


def tool_points(ws: Workspace, Q: np.ndarray) -> np.ndarray:
    """World positions (N, 3) of the grasp point between the fingers for configurations Q (N, dof)."""
    T = ws.robot.tool_pose(Q)
    rs = ws.scene.spec.robot
    return T[:, :3, 3] + T[:, :3, :3] @ (rs.tool_axes()[0] * rs.grasp_offset)


def edge_polylines(ws: Workspace, edges: np.ndarray, max_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """Tool-point segments (M, 2, 3) of roadmap `edges` (rows into roadmap.edges) and each one's edge (M,)."""
    rm = ws.roadmap
    Q, owner = interpolate_many(rm.nodes[rm.edges[edges, 0]], rm.nodes[rm.edges[edges, 1]], rm.resolution,
                                max_steps=max_segments)
    P = tool_points(ws, Q)
    starts = np.nonzero(owner[1:] == owner[:-1])[0]  # every point but an edge's last starts a segment
    return np.stack([P[starts], P[starts + 1]], axis=1).astype(np.float32), edges[owner[starts]]


class RoadmapView:
    """One line-segments node for all edges; `set_labels` recolours it from SPITE labels."""

    def __init__(self, server: viser.ViserServer, ws: Workspace, max_segments: int = MAX_SEGMENTS_PER_EDGE,
                 max_drawn: int | None = MAX_DRAWN_SEGMENTS) -> None:
        self.server = server
        self.ws = ws
        E = len(ws.roadmap.edges)
        self.points, self.owner = edge_polylines(ws, np.arange(E), max_segments)
        self.labels = np.full(E, VALID, dtype=np.int8)
        # Level of detail: at most `max_drawn` segments (None: no limit), the most relevant edges first.
        self.max_drawn = max_drawn
        self.focus: np.ndarray | None = None  # a world point (the selected object): edges nearer it come first
        self.first: np.ndarray | None = None  # edge rows drawn before any other (the selected object's blocked ones)
        self.lod_counts = (0, 0)  # (edges drawn, edges the shown labels select), after the last send
        self._edge_segments = np.bincount(self.owner, minlength=E)
        mids = np.zeros((E, 3))
        np.add.at(mids, self.owner, self.points.mean(axis=1))
        self._edge_mid = mids / np.maximum(self._edge_segments, 1)[:, None]
        # Without a focus, an even sample of the roadmap: a fixed random order (deterministic).
        self._rank = np.random.default_rng(0).permutation(E).astype(float) / max(E, 1)
        self._order_key: object = ()  # the focus cell `_order` was sorted for
        self._order = np.arange(E)
        # The ~10k free edges fill the arm's whole reach and hide the scene, so they start hidden: what
        # shows is what the objects change (unknown and invalid edges) and the best path.
        self.shown = {VALID: False, UNKNOWN: True, INVALID: True}
        self._palette = np.zeros((256, 3), dtype=np.uint8)  # indexed by the label's byte, so negatives work
        for label, rgb in LINE_COLORS.items():
            self._palette[np.uint8(label % 256)] = rgb
        # Created empty: the first `set_labels` sends only the segments that are shown.
        one = np.zeros((1, 2, 3), np.float32)
        self.edges = server.scene.add_line_segments(
            "/roadmap/edges", one, np.zeros((1, 2, 3), np.uint8), thickness=EDGE_THICKNESS_PX, thickness_units="screen",
            visible=False)
        self.best = server.scene.add_line_segments(
            "/roadmap/best", one, np.tile(np.array(BEST_PATH_LINE, np.uint8), (1, 2, 1)),
            thickness=BEST_PATH_THICKNESS_PX, thickness_units="screen", visible=False)
        self.best_shown = True
        self.has_path = False
        self.path_edges: np.ndarray | None = None  # edge rows of the highlighted path
        self._sent_key: tuple[object, ...] | None = None  # the drawing last sent (see _drawing_key)
        self.sends = 0  # how many times new edge colours went out (tests and the benchmark read it)
        self.only: np.ndarray | None = None  # edge rows to draw (an object's blocked edges); None: all shown labels
        # What the step is about: without `all_edges`, only these edge rows are drawn (the highlighted path's, and
        # the edges whose labels the last change of arrangement changed), so the first view is not a tangle.
        self.all_edges = True
        self.changed = np.zeros(0, np.int64)  # edge rows whose label the last relabelling that changed any changed
        self.about = np.zeros(0, np.int64)
        self._labelled = False

    @property
    def segment_count(self) -> int:
        return len(self.points)

    def _colors(self, labels: np.ndarray, rows: np.ndarray | slice) -> np.ndarray:
        rgb = self._palette[labels[self.owner[rows]].view(np.uint8)]
        return np.repeat(rgb[:, None, :], 2, axis=1)

    def set_labels(self, labels: np.ndarray) -> None:
        """Recolour the edges with new SPITE labels (E,); hidden labels drop out of the drawing."""
        new = np.asarray(labels, dtype=np.int8).copy()
        if self._labelled and len(new) == len(self.labels):  # (the first labels change nothing: they are the start)
            diff = np.flatnonzero(new != self.labels)
            if len(diff):
                self.changed = diff
        self.labels = new
        self._labelled = True
        self._update_about()
        self._send()

    def _update_about(self) -> None:
        path = np.zeros(0, np.int64) if self.path_edges is None else self.path_edges
        self.about = np.union1d(self.changed, path).astype(np.int64)

    def set_all_edges(self, on: bool) -> None:
        """Draw every edge the shown labels select (on) or only what the step is about (off)."""
        self.all_edges = bool(on)
        self._send()

    def set_shown(self, label: int, shown: bool) -> None:
        self.shown[label] = shown
        self._send()

    def set_only(self, edges: np.ndarray | None) -> None:
        """Draw only these edge rows (still filtered by the shown labels); None draws every edge again."""
        self.only = None if edges is None else np.asarray(edges, dtype=np.int64)
        self._send()

    def shown_edges(self) -> np.ndarray:
        """Edge mask (E,): the edges the shown labels (and `only`) select, before the level of detail."""
        keep = np.isin(self.labels, [k for k, v in self.shown.items() if v])
        if self.only is not None:
            only = np.zeros(len(keep), bool)
            only[self.only] = True
            keep &= only
        if not self.all_edges:
            about = np.zeros(len(keep), bool)
            about[self.about] = True
            keep &= about
        return keep

    def _focus_cell(self) -> tuple[int, ...] | None:
        """The LOD_FOCUS_CELL the focus is in (None without a focus): the drawing changes only when it does."""
        return None if self.focus is None else tuple(np.round(np.asarray(self.focus) / LOD_FOCUS_CELL).astype(int))

    def _lod_order(self) -> np.ndarray:
        """Every edge row, nearest the focus first (or in the fixed even-sample order without one); cached while
        the focus stays within the same LOD_FOCUS_CELL, so a drag update only walks it."""
        key = self._focus_cell()
        if self._order_key != key:
            if self.focus is None:
                self._order = np.argsort(self._rank)
            else:
                self._order = np.argsort(np.linalg.norm(self._edge_mid - np.asarray(self.focus), axis=1))
            self._order_key = key
        return self._order

    def lod_edges(self, keep: np.ndarray) -> np.ndarray:
        """Of the selected edges (mask), those drawn: every one if their segments fit in `max_drawn`, else the most
        relevant ones that fit (the `first` edges, then by label tier, then nearest the focus or an even sample)."""
        if self.max_drawn is None or int(self._edge_segments[keep].sum()) <= self.max_drawn:
            return keep
        order = self._lod_order()
        tier = np.zeros(256, np.int8)
        for label, t in LOD_TIER.items():
            tier[np.uint8(label % 256)] = t
        t_edge = tier[self.labels.view(np.uint8)]
        if self.first is not None and len(self.first):
            t_edge[self.first] = 0
        out = np.zeros(len(keep), bool)
        budget = self.max_drawn
        for t in range(4):  # tier by tier, each walked in the cached order
            rows = order[keep[order] & (t_edge[order] == t)]
            segs = np.cumsum(self._edge_segments[rows])
            fits = segs <= budget
            out[rows[fits]] = True
            if not fits.all():
                break
            budget -= int(segs[-1]) if len(segs) else 0
        return out

    @property
    def lod_active(self) -> bool:
        """The level of detail leaves some selected edges out."""
        return self.lod_counts[0] < self.lod_counts[1]

    def lod_note(self) -> str:
        """'drawing 9,800 of 96,000 edges ...' when the level of detail leaves some out, else ''."""
        drawn, shown = self.lod_counts
        if not self.all_edges:
            return (f"drawing {drawn:,} edges: what the step is about (the path's edges and those the last move "
                    f"relabelled); tick All edges for every one")
        if drawn >= shown:
            return ""
        near = "nearest the selected object" if self.focus is not None else "an even sample of the roadmap"
        return (f"drawing {drawn:,} of {shown:,} edges ({self.max_drawn:,} segments at most, so the page stays fluid): "
                f"the selected object's blocked edges first, then invalid, unknown, valid; {near}")

    def drawn_rows(self) -> np.ndarray:
        """Rows into `points`/`owner` of the segments currently drawn, in the order sent."""
        everything = all(self.shown.values()) and self.only is None and self.all_edges
        if everything and (self.max_drawn is None or len(self.points) <= self.max_drawn):
            self.lod_counts = (len(self.labels), len(self.labels))
            return np.arange(len(self.points))
        keep = self.shown_edges()
        drawn = self.lod_edges(keep)
        self.lod_counts = (int(drawn.sum()), int(keep.sum()))
        return np.flatnonzero(drawn[self.owner])

    def _drawing_key(self) -> tuple[object, ...]:
        """Everything the drawing depends on: a send with the same key would send the same arrays again."""
        return (self.labels.tobytes(), tuple(self.shown.items()), self.max_drawn, self._focus_cell(),
                None if self.only is None else self.only.tobytes(), self.all_edges,
                None if self.all_edges else self.about.tobytes(),
                None if self.first is None else np.asarray(self.first).tobytes())

    def _send(self) -> None:
        # A drop refreshes the labels twice (the drop, then the session reset); at a burst of drops from several
        # tabs, sending the same edges again would only queue megabytes to every page.
        key = self._drawing_key()
        if key == self._sent_key:
            return
        self._sent_key = key
        if all(self.shown.values()) and self.only is None and self.all_edges and (
                self.max_drawn is None or len(self.points) <= self.max_drawn):
            self.lod_counts = (len(self.labels), len(self.labels))
            if len(self.edges.points) != len(self.points):
                with self.server.atomic():
                    self.edges.points = self.points
                    self.edges.colors = self._colors(self.labels, slice(None))
            else:
                self.edges.colors = self._colors(self.labels, slice(None))
        else:
            rows = self.drawn_rows()
            if len(rows) == 0:
                self.edges.visible = False
                self.sends += 1
                return
            with self.server.atomic():
                self.edges.points = self.points[rows]
                self.edges.colors = self._colors(self.labels, rows)
        self.edges.visible = True
        self.sends += 1

    def edge_colors(self) -> np.ndarray:
        """The colours (M, 3) the edge node currently carries, one per drawn segment."""
        c = np.asarray(self.edges.colors)
        return c[:, 0] if c.ndim == 3 else np.tile(c, (len(self.edges.points), 1))

    def show_path(self, edges: np.ndarray | None) -> None:
        """Highlight a roadmap path (edge rows), drawn through every intermediate; None hides it."""
        self.has_path = edges is not None and len(edges) > 0
        self.path_edges = np.asarray(edges, dtype=np.int64) if edges is not None and self.has_path else None
        self._update_about()
        if not self.all_edges:
            self._send()
        if not self.has_path:
            self.best.visible = False
            return
        pts, _ = edge_polylines(self.ws, np.asarray(edges), max_segments=64)
        with self.server.atomic():
            self.best.points = pts
            self.best.colors = np.tile(np.array(BEST_PATH_LINE, np.uint8), (len(pts), 2, 1))
            self.best.visible = self.best_shown

    def set_best_shown(self, shown: bool) -> None:
        self.best_shown = shown
        self.best.visible = shown and self.has_path
