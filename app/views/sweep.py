"""SPITE made visible: the inflated boxes of one roadmap edge's swept volume (or of a whole path), the boxes an
object meets in red, the held object's part in purple when carrying, the picked edge drawn thick."""

from __future__ import annotations

import numpy as np
import viser
from slrs_app.views.colors import line_rgb

from slrs.drawing import EdgeSweep

ARM_COLOR = (70, 130, 230)
HIT_COLOR = (225, 30, 30)
HELD_COLOR = (150, 60, 200)
PICKED_COLOR = (20, 20, 20)
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
_FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                   [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], dtype=np.uint32)


def box_mesh(centres: np.ndarray, rotations: np.ndarray, halves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One triangle mesh (vertices, faces) of oriented boxes (n): 8 corners and 12 triangles each."""
    n = len(centres)
    if n == 0:
        return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
    local = _CORNERS[None] * halves[:, None, :]  # (n, 8, 3)
    verts = centres[:, None, :] + np.einsum("nij,nkj->nki", rotations, local)
    faces = (_FACES[None] + 8 * np.arange(n, dtype=np.uint32)[:, None, None]).reshape(-1, 3)
    return verts.reshape(-1, 3).astype(np.float32), faces


class SweepView:
    """Draws EdgeSweeps: `show(sweeps, picked_segments, carrying)`, `clear()`."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.sweeps: list[EdgeSweep] = []
        self._handles: list[viser.SceneNodeHandle] = []

    def clear(self) -> None:
        with self.server.atomic():
            for h in self._handles:
                h.remove()
        self._handles = []
        self.sweeps = []

    def show(self, sweeps: list[EdgeSweep], picked: np.ndarray | None = None, carrying: bool = False) -> None:
        """Draw the boxes of `sweeps` (arm parts blue, boxes a blocker meets red, the held part purple when
        `carrying`), and the picked edge's gripper path (segments (M, 2, 3)) thick and dark."""
        self.clear()
        self.sweeps = list(sweeps)
        if not sweeps:
            return
        cat = {k: np.concatenate([getattr(s, k) for s in sweeps]) for k in ("centres", "rotations", "halves", "hit")}
        held = np.concatenate([s.held for s in sweeps])
        groups = (("arm", ~held & ~cat["hit"], ARM_COLOR, 0.12), ("hit", cat["hit"], HIT_COLOR, 0.45),
                  ("held", held & ~cat["hit"], HELD_COLOR, 0.2))
        with self.server.atomic():
            for name, mask, color, opacity in groups:
                if name == "held" and not carrying:
                    continue
                if not mask.any():
                    continue
                v, f = box_mesh(cat["centres"][mask], cat["rotations"][mask], cat["halves"][mask])
                self._handles.append(self.server.scene.add_mesh_simple(
                    f"/sweep/{name}", v, f, color=color, opacity=opacity, flat_shading=True, side="double",
                    cast_shadow=False, receive_shadow=False))
            if picked is not None and len(picked):
                self._handles.append(self.server.scene.add_line_segments(
                    "/sweep/edge", np.asarray(picked, np.float32),
                    np.tile(np.array(line_rgb(PICKED_COLOR), np.uint8), (len(picked), 2, 1)),
                    thickness=5.0, thickness_units="screen"))
