"""Where an object may stand: the pose rules (walls, obstacles, supports, other objects) and the snap rule.

Objects and obstacles are placed shapes (slrs `Placed`): two overlap when fcl
finds them deeper in each other than CONTACT_TOL, so standing on a board or
side by side is fine. Nothing here depends on which shapes they are.
"""

from __future__ import annotations

import numpy as np
from slrs_app.model.layout import Layout, object_pose

from slrs import Placed, Scene, SlrsError
from slrs.drawing import overlap_depth

CONTACT_TOL = 1e-4  # an object standing on a board touches it; only deeper overlaps count
ON_BOARD_TOL = 1e-3  # how far (m) an object's bottom may be from a board's top and still stand on it


class PoseRefused(SlrsError):
    """An object cannot stand there (inside a wall, on another object, off the shelf), or an edit is impossible."""


def footprints_overlap(objects: list[Placed], others: list[Placed]) -> np.ndarray:
    """(N, M) bool: does placed shape objects[i] overlap others[j] (deeper than CONTACT_TOL)?"""
    out = np.zeros((len(objects), len(others)), dtype=bool)
    if not objects or not others:
        return out
    # Only pairs whose bounds meet can overlap: a drop's snap tests every placement against every object.
    A, B = np.array([o.aabb() for o in objects]), np.array([o.aabb() for o in others])
    near = np.all(A[:, None, 0] <= B[None, :, 1], axis=-1) & np.all(B[None, :, 0] <= A[:, None, 1], axis=-1)
    for i, j in zip(*np.nonzero(near)):
        out[i, j] = overlap_depth(objects[i], others[j]) > CONTACT_TOL
    return out


# -- rules ---------------------------------------------------------------------------------------
def overlapping(scene: Scene, layout: Layout, centre: np.ndarray, exclude: str | None = None,
                shape: int | None = None, yaw: float | None = None) -> str | None:
    """The first object (but `exclude`) that an object at `centre` would overlap, or None.

    The object at `centre` is `exclude` (its shape and yaw), or a new one of `shape` turned by `yaw`.
    """
    names = [n for n in layout.names if n != exclude]
    if not names:
        return None
    s = layout.shape_of(exclude) if shape is None else shape
    y = (layout.yaws.get(exclude, 0.0) if exclude is not None else 0.0) if yaw is None else yaw
    me = Placed(scene.shapes[s], object_pose(centre, y))
    hit = footprints_overlap([me], layout.others_placed(scene, exclude))[0]
    return names[int(np.argmax(hit))] if hit.any() else None


def _supports(scene: Scene) -> list[Placed]:
    """What objects stand on: the shelf's boards and the box obstacles with a level top."""
    boards = [b for b in scene.shelf_boxes if b.name.startswith("board")]
    tops = [o for o in scene.obstacles if o.shape.type == "box" and o.shape.geometry_pose(o.pose)[2, 2] > 1 - 1e-6]
    return boards + tops


def _stands_on(obj: Placed, support: Placed) -> bool:
    """Is the object's bottom on the support's top face, its centre above that face?"""
    G = support.shape.geometry_pose(support.pose)
    half = support.half
    local = G[:3, :3].T @ (obj.pose[:3, 3] - G[:3, 3])
    bottom = obj.aabb()[0, 2]
    return bool(abs(bottom - (G[2, 3] + half[2])) < ON_BOARD_TOL and np.all(np.abs(local[:2]) <= half[:2]))


def check_pose(scene: Scene, layout: Layout, name: str, centre: np.ndarray) -> None:
    """Raise PoseRefused unless object `name` can stand upright at `centre`: not in a wall or an obstacle, on a
    board (or a box it may stand on), clear of the other objects."""
    obj = layout.placed(scene, name, centre)
    for b in scene.statics:
        if overlap_depth(obj, b) > CONTACT_TOL:
            where = b.name.replace('_', ' ')
            raise PoseRefused(f"{name} at ({centre[0]:.3f}, {centre[1]:.3f}) would be inside the {where}")
    if not any(_stands_on(obj, s) for s in _supports(scene)):
        raise PoseRefused(f"{name} at ({centre[0]:.3f}, {centre[1]:.3f}) would be off the shelf")
    other = overlapping(scene, layout, centre, exclude=name)
    if other is not None:
        raise PoseRefused(f"{name} would overlap {other}")


def nearest_placement(scene: Scene, layout: Layout, centre: np.ndarray, exclude: str | None = None) -> int:
    """Index of the placement nearest to `centre` (for an object of `exclude`'s shape); with `exclude`, only
    placements where it would be clear of the other objects (the snap target of a drop of `exclude`)."""
    s = layout.shape_of(exclude)
    centres = scene.object_centres(s)
    d = np.linalg.norm(centres - centre, axis=1)
    if exclude is not None:
        others = layout.others_placed(scene, exclude)
        if others:
            standing = [scene.placed(i, s) for i in range(len(centres))]
            d[footprints_overlap(standing, others).any(axis=1)] = np.inf
    return int(np.argmin(d))


def nearest_free_placement(scene: Scene, layout: Layout, centre: np.ndarray, name: str) -> int | None:
    """Index of the placement nearest to `centre` where object `name` would stand clear of every other object,
    or None when there is none (where a refused drop goes when its own spot was taken meanwhile)."""
    i = nearest_placement(scene, layout, centre, exclude=name)
    others = layout.others_placed(scene, name)
    if others and footprints_overlap([scene.placed(i, layout.shape_of(name))], others).any():
        return None  # every placement is taken: nearest_placement fell back to an occupied one
    return i


def placement_at(scene: Scene, centre: np.ndarray, shape: int = 0) -> int | None:
    """The placement where an object of `shape` stands with centre `centre`, or None when `centre` is off the grid."""
    d = np.linalg.norm(scene.object_centres(shape) - centre, axis=1)
    return int(np.argmin(d)) if d.min() < 1e-6 else None


def free_placements(scene: Scene, layout: Layout, shape: int = 0) -> list[int]:
    """Placements no object stands on and where a new object of `shape` would overlap none."""
    taken = {i for i in layout.placement_of.values() if i is not None}
    centres = scene.object_centres(shape)
    return [i for i in range(len(scene.placements))
            if i not in taken and overlapping(scene, layout, centres[i], shape=shape,
                                              yaw=scene.placements[i].yaw) is None]
