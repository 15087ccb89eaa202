"""Where an object may stand: the pose rules (walls, boards, other objects) and the snap-to-placement rule.

The only functions here that know the objects' shape are `object_aabb` and
`footprints_overlap` (today every object is the scene's upright cylinder); a
new object shape changes those two and nothing else in the workbench's rules.
"""

from __future__ import annotations

import numpy as np
from slrs_app.model.layout import Layout

from slrs import Scene, SlrsError, aabb_overlap

CONTACT_TOL = 1e-4  # an object standing on a board touches it; only deeper overlaps count
ON_BOARD_TOL = 1e-3  # how far (m) an object's bottom may be from a board's top and still stand on it


class PoseRefused(SlrsError):
    """An object cannot stand there (inside a wall, on another object, off the shelf), or an edit is impossible."""


# -- the objects' shape ------------------------------------------------------------------------
def object_aabb(scene: Scene, name: str | None, centre: np.ndarray) -> np.ndarray:
    """Axis-aligned bounds (2, 3) of object `name` standing upright at `centre`."""
    return scene.cylinder.aabb_at(centre)


def footprints_overlap(scene: Scene, centres: np.ndarray, others: np.ndarray) -> np.ndarray:
    """(N, M) bool: would an object at `centres[i]` overlap one at `others[j]` (both standing upright)?

    Identical upright cylinders overlap when their centres are closer than a diameter on the board.
    """
    C, O = np.asarray(centres, dtype=float).reshape(-1, 3), np.asarray(others, dtype=float).reshape(-1, 3)
    d = np.linalg.norm(C[:, None, :2] - O[None, :, :2], axis=2)
    return d < 2 * scene.cylinder.radius


# -- rules ---------------------------------------------------------------------------------------
def overlapping(scene: Scene, layout: Layout, centre: np.ndarray, exclude: str | None = None) -> str | None:
    """The first object (but `exclude`) that an object at `centre` would overlap, or None."""
    names = [n for n in layout.names if n != exclude]
    if not names:
        return None
    hit = footprints_overlap(scene, centre, layout.others(exclude))[0]
    return names[int(np.argmax(hit))] if hit.any() else None


def check_pose(scene: Scene, layout: Layout, name: str, centre: np.ndarray) -> None:
    """Raise PoseRefused unless object `name` can stand upright at `centre`: not in a wall, on a board, clear of
    the other objects."""
    box = object_aabb(scene, name, centre)
    shrunk = box + np.array([[CONTACT_TOL] * 3, [-CONTACT_TOL] * 3])
    for b in scene.shelf_boxes:
        if aabb_overlap(shrunk[None], b.aabb())[0]:
            raise PoseRefused(f"{name} at ({centre[0]:.3f}, {centre[1]:.3f}) would be inside the {b.name.replace('_', ' ')}")
    boards = [b.aabb() for b in scene.shelf_boxes if b.name.startswith("board")]
    bottom = box[0, 2]
    on_board = any(abs(bottom - bb[1, 2]) < ON_BOARD_TOL and np.all(centre[:2] >= bb[0, :2])
                   and np.all(centre[:2] <= bb[1, :2]) for bb in boards)
    if not on_board:
        raise PoseRefused(f"{name} at ({centre[0]:.3f}, {centre[1]:.3f}) would be off the shelf")
    other = overlapping(scene, layout, centre, exclude=name)
    if other is not None:
        raise PoseRefused(f"{name} would overlap {other}")


def nearest_placement(scene: Scene, layout: Layout, centre: np.ndarray, exclude: str | None = None) -> int:
    """Index of the placement nearest to `centre`; with `exclude`, only placements clear of the other objects
    (the snap target of a drop of `exclude`)."""
    centres = scene.object_centres()
    d = np.linalg.norm(centres - centre, axis=1)
    if exclude is not None:
        others = layout.others(exclude)
        if len(others):
            d[footprints_overlap(scene, centres, others).any(axis=1)] = np.inf
    return int(np.argmin(d))


def placement_at(scene: Scene, centre: np.ndarray) -> int | None:
    """The placement whose object centre is `centre`, or None when `centre` is off the grid."""
    d = np.linalg.norm(scene.object_centres() - centre, axis=1)
    return int(np.argmin(d)) if d.min() < 1e-6 else None


def free_placements(scene: Scene, layout: Layout) -> list[int]:
    """Placements no object stands on and where a new object would overlap none."""
    taken = {i for i in layout.placement_of.values() if i is not None}
    centres = scene.object_centres()
    return [i for i in range(len(scene.placements))
            if i not in taken and overlapping(scene, layout, centres[i]) is None]
