"""The roadmap drawn as the gripper's paths, coloured by SPITE label, plus the highlighted best path.

Each roadmap edge becomes a few line segments through the tool point of evenly
spaced intermediates (the C-space edge is a straight line, so sampling it at
even parameters is the same as subsampling its intermediates). All edges live
in ONE line-segments node because viser rebuilds a node's whole geometry on
any change; the best path is a second, tiny node so highlighting it is cheap.
"""

from __future__ import annotations

import numpy as np
import viser
from slrs_app.views.colors import line_rgb, shown_unlit

from slrs import INVALID, UNKNOWN, VALID, Workspace, interpolate_many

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


def tool_points(ws: Workspace, Q: np.ndarray) -> np.ndarray:
    """World positions (N, 3) of the grasp point between the fingers for configurations Q (N, dof)."""
    T = ws.robot.tool_pose(Q)
    return T[:, :3, 3] + T[:, :3, 2] * ws.scene.spec.robot.grasp_offset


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

    def __init__(self, server: viser.ViserServer, ws: Workspace, max_segments: int = MAX_SEGMENTS_PER_EDGE) -> None:
        self.server = server
        self.ws = ws
        self.points, self.owner = edge_polylines(ws, np.arange(len(ws.roadmap.edges)), max_segments)
        self.labels = np.full(len(ws.roadmap.edges), VALID, dtype=np.int8)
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
        self.sends = 0  # how many times new edge colours went out (tests and the benchmark read it)
        self.only: np.ndarray | None = None  # edge rows to draw (an object's blocked edges); None: all shown labels

    @property
    def segment_count(self) -> int:
        return len(self.points)

    def _colors(self, labels: np.ndarray, rows: np.ndarray | slice) -> np.ndarray:
        rgb = self._palette[labels[self.owner[rows]].view(np.uint8)]
        return np.repeat(rgb[:, None, :], 2, axis=1)

    def set_labels(self, labels: np.ndarray) -> None:
        """Recolour the edges with new SPITE labels (E,); hidden labels drop out of the drawing."""
        self.labels = np.asarray(labels, dtype=np.int8).copy()
        self._send()

    def set_shown(self, label: int, shown: bool) -> None:
        self.shown[label] = shown
        self._send()

    def set_only(self, edges: np.ndarray | None) -> None:
        """Draw only these edge rows (still filtered by the shown labels); None draws every edge again."""
        self.only = None if edges is None else np.asarray(edges, dtype=np.int64)
        self._send()

    def drawn_rows(self) -> np.ndarray:
        """Rows into `points`/`owner` of the segments currently drawn, in the order sent."""
        if all(self.shown.values()) and self.only is None:
            return np.arange(len(self.points))
        keep = np.isin(self.labels[self.owner], [k for k, v in self.shown.items() if v])
        if self.only is not None:
            keep &= np.isin(self.owner, self.only)
        return np.nonzero(keep)[0]

    def _send(self) -> None:
        if all(self.shown.values()) and self.only is None:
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
