"""The generated shelf of a scene's [shelf] table: its frame and its boxes (boards, walls, top)."""

from __future__ import annotations

import numpy as np

from slrs.geometry.shapes import Box, Placed
from slrs.geometry.transforms import transform
from slrs.model.scene_spec import SceneError, SceneSpec, ShelfSpec


def shelf_frame(s: ShelfSpec) -> np.ndarray:
    """Front-centre of the lowest board's top face, x into the shelf, z up."""
    return transform(s.front_xyz, [0.0, 0.0, np.deg2rad(s.yaw_deg)])


def need_shelf(spec: SceneSpec, where: str, fld: str) -> ShelfSpec:
    """The generated shelf, for a field that refers to it; a scene without one says how to get it."""
    if spec.shelf_used is None:
        raise SceneError(f"{where}: field {fld}: refers to the shelf, but the scene has none (a scene with "
                         "obstacles gets a generated shelf only from a [shelf] table)")
    return spec.shelf_used


def shelf_boxes(s: ShelfSpec | None) -> list[Placed]:
    """Boards, side walls, back wall and top of the shelf, in the world frame (none without a shelf)."""
    if s is None:
        return []
    base = shelf_frame(s)
    t, w, d = s.board_thickness, s.wall_thickness, s.depth
    level_h = s.clearance + t
    total_h = s.levels * level_h
    outer_w = s.width + 2 * w
    boxes: list[Placed] = []

    def add(name: str, size: list[float], centre: list[float]) -> None:
        boxes.append(Placed(Box((size[0], size[1], size[2])), base @ transform(centre), name))

    for lv in range(s.levels + 1):
        z = lv * level_h - t / 2.0
        name = "board" if lv == 0 else ("top" if lv == s.levels else f"board{lv}")
        add(name, [d + w, outer_w, t], [(d + w) / 2.0, 0.0, z])
    zc = total_h / 2.0 - t / 2.0
    hz = total_h + t
    add("wall_left", [d + w, w, hz], [(d + w) / 2.0, s.width / 2.0 + w / 2.0, zc])
    add("wall_right", [d + w, w, hz], [(d + w) / 2.0, -s.width / 2.0 - w / 2.0, zc])
    add("wall_back", [w, outer_w, hz], [d + w / 2.0, 0.0, zc])
    return boxes


# -- object shapes --------------------------------------------------------------------------------------
