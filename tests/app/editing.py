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
