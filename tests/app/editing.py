"""Driving the workbench's Editor as a listener and a dragging client would (no viser)."""

from __future__ import annotations

import numpy as np
from slrs_app.model.editor import Editor, EditorListener


class Recorder(EditorListener):
    """Remembers what the editor told it."""

    def __init__(self) -> None:
        self.refusals: list[tuple[str, str, object | None]] = []
        self.edits = 0
        self.resets = 0
        self.shown: list[dict[str, np.ndarray]] = []
        self.best: list[np.ndarray | None] = []

    def refused(self, title: str, body: str, client: object | None) -> None:
        self.refusals.append((title, body, client))

    def edited(self) -> None:
        self.edits += 1

    def objects_reset(self) -> None:
        self.resets += 1

    def objects_shown(self, centres: dict[str, np.ndarray], robot: np.ndarray | None) -> None:
        self.shown.append(centres)

    def labels_refreshed(self, labels: np.ndarray, best_path: np.ndarray | None) -> None:
        self.best.append(best_path)


def drop(editor: Editor, name: str, points: list[np.ndarray], client: object | None = None) -> None:
    """A whole gizmo drag: start at the object, updates through `points`, release at the last one; then wait
    until the editor has acted on it."""
    editor.drag(name, editor.layout.centres[name], "start", client)
    for p in points:
        editor.drag(name, p, "update", client)
    editor.drag(name, points[-1], "end", client)
    assert editor.drag_worker.wait_idle(10.0)


IMPOSSIBLE_DROPS = ("wall", "other object", "off the shelf")


def impossible_drop(editor: Editor, where: str) -> np.ndarray:
    """Where blue lands when dropped inside the left wall, on red, or off the shelf (`where`, one of
    IMPOSSIBLE_DROPS): every one a drop the editor must refuse."""
    origin = editor.layout.centres["blue"]
    wall = next(b for b in editor.ws.scene.shelf_boxes if b.name == "wall_left")
    return {"wall": np.array([origin[0], wall.pose[1, 3], origin[2]]),
            "other object": editor.layout.centres["red"] + [0.01, 0.0, 0.0],
            "off the shelf": np.array([0.2, 0.0, origin[2]])}[where]
