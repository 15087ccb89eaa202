"""Placements: the spots objects may stand on, laid out from a scene spec and checked.

A grid on the shelf's boards ([grid]), named placements on the shelf or on box obstacles ([[placements]]), and
one start placement per MoveIt movable object, set down on the box top under it. Every object shape must fit on
each placement's surface, under the shelf's clearance, clear of the static obstacles and of the objects on
neighbouring named placements; each error names the file, the field and the value.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from slrs.geometry.shapes import SUPPORT_CLEARANCE, Box, Placed, Shape, pose_yaw, yaw_matrix
from slrs.geometry.transforms import transform
from slrs.model.moveit import Movable
from slrs.model.scene_spec import DEFAULT_SHAPE, GridSpec, SceneError, SceneSpec
from slrs.model.shelf import need_shelf, shelf_boxes, shelf_frame

MAX_SINK = 0.01  # m: how far an object's bottom may lie above or below the box top it is set down on


@dataclass(frozen=True)
class Placement:
    """A spot on a support surface where an object may stand.

    `base` is the centre of the footprint on the surface; `yaw` turns the standing object about
    the vertical (grid placements follow the shelf); `surface_yaw` is the turn of the surface's own
    frame (the shelf's, or the box's it stands on), which grasp yaws are measured from. Grid
    placements have their row and column, named ones -1.
    """

    index: int
    name: str
    level: int
    row: int
    col: int
    base: np.ndarray
    yaw: float = 0.0
    support: str = "shelf"  # the shelf, or the box obstacle it stands on
    surface_yaw: float = 0.0  # world yaw (rad) of the support surface's x axis

    @property
    def pose(self) -> np.ndarray:
        """The support frame at this placement (4x4): origin at `base` on the surface, z up, turned by `yaw`."""
        T = np.eye(4)
        if self.yaw != 0.0:
            T[:3, :3] = yaw_matrix(self.yaw)
        T[:3, 3] = self.base
        return T

    def object_centre(self, height: float) -> np.ndarray:
        return self.base + np.array([0.0, 0.0, height / 2.0])


def placement_name(level: int, row: int, col: int) -> str:
    """A grid placement's name: r<row>c<col> on the lowest level, l<level>r<row>c<col> above it."""
    return f"r{row}c{col}" if level == 0 else f"l{level}r{row}c{col}"


def shape_field(name: str, fld: str) -> str:
    """The scene file field that sets shape `name`'s size (for errors)."""
    return f"objects.{fld}" if name == DEFAULT_SHAPE else f"shapes.{name}"


def _grid_placements(spec: SceneSpec, g: GridSpec, shapes: list[Shape], shape_names: list[str],
                     where: str) -> tuple[list[Placement], list[Placement]]:
    s = need_shelf(spec, where, "grid")
    base = shelf_frame(s)
    yaw = float(np.deg2rad(s.yaw_deg))
    level_h = s.clearance + s.board_thickness
    levels = list(range(s.levels)) if g.levels is None else g.levels
    for lv in levels:
        if not 0 <= lv < s.levels:
            raise SceneError(f"{where}: field grid.levels: level {lv} does not exist (the shelf has {s.levels})")
    names_all = {placement_name(lv, r, c) for lv in levels for r in range(g.rows) for c in range(g.cols)}
    for name in g.excluded:
        if name not in names_all:
            raise SceneError(f"{where}: field grid.excluded: {name!r} is not a placement of the grid")
    halves = np.stack([sh.footprint_half(0.0) for sh in shapes])  # along the shelf's depth and width
    ex, ey = float(halves[:, 0].max()), float(halves[:, 1].max())
    usable: list[Placement] = []
    excluded: list[Placement] = []
    for lv in levels:
        for r in range(g.rows):
            for c in range(g.cols):
                x = g.front_margin + r * g.row_spacing
                y = (c - (g.cols - 1) / 2.0) * g.col_spacing
                if x + ex > s.depth or x - ex < 0:
                    raise SceneError(f"{where}: field grid: row {r} at depth {x:.3f} m lies outside the shelf "
                                     f"(depth {s.depth})")
                if abs(y) + ey > s.width / 2.0:
                    raise SceneError(f"{where}: field grid: column {c} at {y:+.3f} m lies outside the shelf "
                                     f"(width {s.width})")
                xyz = (base @ np.array([x, y, lv * level_h, 1.0]))[:3]
                name = placement_name(lv, r, c)
                lst = excluded if name in g.excluded else usable
                lst.append(Placement(len(lst), name, lv, r, c, xyz, yaw, "shelf", yaw))
    for k, sh in enumerate(shapes):
        hx, hy = halves[k]
        if g.row_spacing < 2 * hx or g.col_spacing < 2 * hy:
            spacing = min(g.row_spacing, g.col_spacing)
            if shape_names[k] == DEFAULT_SHAPE:
                raise SceneError(f"{where}: field objects.radius: {spec.objects.radius} makes objects on neighbouring "
                                 f"placements overlap (spacing {spacing})")
            raise SceneError(f"{where}: field shapes.{shape_names[k]}: a {sh.describe()} is "
                             f"{2 * hx:.3f} x {2 * hy:.3f} m on the board, so objects on neighbouring placements "
                             f"overlap (row spacing {g.row_spacing}, column spacing {g.col_spacing})")
    return usable, excluded


def _box_top(sup: Placed, at: str) -> tuple[np.ndarray, np.ndarray]:
    """(frame at the centre of a box's top face, z up; half extents (3,)), for objects standing on it."""
    assert isinstance(sup.shape, Box)
    G = sup.shape.geometry_pose(sup.pose)
    if G[2, 2] < 1.0 - 1e-6:
        raise SceneError(f"{at}: the top of box {sup.name!r} is not level, so nothing can stand on it")
    half = np.asarray(sup.shape.size) / 2.0
    return G @ transform([0.0, 0.0, half[2]]), half


def _check_fits(shapes: list[Shape], xy: np.ndarray, yaw: float, lo: np.ndarray, hi: np.ndarray, on: str,
                at: str) -> None:
    for sh in shapes:
        fh = sh.footprint_half(yaw)
        if np.any(xy - fh < lo - 1e-9) or np.any(xy + fh > hi + 1e-9):
            raise SceneError(f"{at}: a {sh.describe()} at {[round(float(v), 4) for v in xy]} does not fit on {on} "
                             f"(x in [{lo[0]:.3f}, {hi[0]:.3f}], y in [{lo[1]:.3f}, {hi[1]:.3f}] m)")


def _named_placements(spec: SceneSpec, shapes: list[Shape], obstacles: list[Placed], where: str,
                      first: int) -> list[Placement]:
    """The [[placements]] list, each checked to hold every object shape on its support surface."""
    by_name = {o.name: o for o in obstacles}
    out = []
    for i, ps in enumerate(spec.placements):
        at = f"{where}: field placements.{i} ({ps.name})"
        yaw = float(np.deg2rad(ps.yaw_deg))
        xy = np.array(ps.xy, dtype=float)
        if ps.on == "shelf":
            s = need_shelf(spec, where, f"placements.{i}.on")
            if ps.level >= s.levels:
                raise SceneError(f"{at}.level: level {ps.level} does not exist (the shelf has {s.levels})")
            frame = shelf_frame(s) @ transform([xy[0], xy[1], ps.level * (s.clearance + s.board_thickness)])
            lo, hi = np.array([0.0, -s.width / 2.0]), np.array([s.depth, s.width / 2.0])
            level = ps.level
            _check_fits(shapes, xy, yaw, lo, hi, "the shelf board", f"{at}.xy")
            for sh in shapes:
                if sh.height > s.clearance:
                    raise SceneError(f"{at}: a {sh.describe()} does not fit under the {s.clearance} m clearance")
        else:
            sup = by_name.get(ps.on)
            if sup is None or not isinstance(sup.shape, Box):
                boxes = ", ".join(o.name for o in obstacles if isinstance(o.shape, Box)) or "none"
                raise SceneError(f"{at}.on: {ps.on!r} is neither 'shelf' nor a box obstacle (box obstacles: {boxes})")
            top, half = _box_top(sup, f"{at}.on")
            frame = top @ transform([xy[0], xy[1], 0.0])
            level = -1
            _check_fits(shapes, xy, yaw, -half[:2], half[:2], repr(ps.on), f"{at}.xy")
        pose = frame @ transform(rpy=[0.0, 0.0, yaw])
        out.append(Placement(first + i, ps.name, level, -1, -1, pose[:3, 3].copy(), pose_yaw(pose), ps.on,
                             pose_yaw(frame)))
    return out


def _start_placements(movables: list[Movable], shapes: list[Shape], statics: list[Placed], where: str,
                      first: int) -> list[Placement]:
    """One placement per movable object where the planning scene has it, set down on the level box top under it.

    The support is the static box whose top face is within MAX_SINK of the object's bottom and holds its centre
    (the nearest such top); every object shape must fit on it there.
    """
    boxes = [b for b in statics if isinstance(b.shape, Box)]
    out = []
    for i, m in enumerate(movables):
        bottom = m.pose[:3, 3] - np.array([0.0, 0.0, m.shape.resting_offset])
        best: tuple[float, Placed, np.ndarray, np.ndarray, np.ndarray] | None = None
        for b in boxes:
            G = b.shape.geometry_pose(b.pose)
            if G[2, 2] < 1.0 - 1e-6:
                continue
            top, half = _box_top(b, m.at)
            local = np.linalg.inv(top) @ np.append(bottom, 1.0)
            if abs(local[2]) <= MAX_SINK and np.all(np.abs(local[:2]) <= half[:2]):
                if best is None or abs(local[2]) < best[0]:
                    best = (abs(local[2]), b, top, half, local[:2])
        if best is None:
            x, y, z = (round(float(v), 4) for v in bottom)
            raise SceneError(f"{m.at}: a movable object must stand on a static box, but no level box top lies "
                             f"within {MAX_SINK * 1000:.0f} mm of its bottom at ({x}, {y}, {z}) under its centre")
        _, sup, top, half, xy = best
        yaw = pose_yaw(m.pose) - pose_yaw(top)
        _check_fits(shapes, xy, yaw, -half[:2], half[:2], repr(sup.name), m.at)
        pose = top @ transform([xy[0], xy[1], 0.0], [0.0, 0.0, yaw])
        out.append(Placement(first + i, m.name, -1, -1, -1, pose[:3, 3].copy(), pose_yaw(pose), sup.name,
                             pose_yaw(top)))
    return out


def _collide(a: Shape, Ta: np.ndarray, b: Shape, Tb: np.ndarray) -> bool:
    oa, ob = a.collision_object(Ta), b.collision_object(Tb)
    return fcl.collide(oa, ob, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


def _check_clear(places: list[Placement], shapes: list[Shape], shape_names: list[str], obstacles: list[Placed],
                 named: set[str], where: str) -> None:
    """Objects on placements must not meet a static obstacle, nor (for named placements) each other."""
    for p in places:
        for k, sh in enumerate(shapes):
            standing = sh.shrunk(SUPPORT_CLEARANCE)
            T = sh.rest_pose(p.pose)
            for ob in obstacles:
                if _overlap_aabb(standing.aabb(T), ob.aabb()) and _collide(standing, T, ob.shape, ob.pose):
                    fix = "exclude it in grid.excluded" if p.name not in named else "move it"
                    raise SceneError(f"{where}: field {'placements' if p.name in named else 'grid'}: an object "
                                     f"({shape_names[k]}: {sh.describe()}) on placement {p.name!r} would overlap "
                                     f"obstacle {ob.name!r} ({fix})")
    for i, a in enumerate(places):
        for b in places[i + 1:]:
            if a.name not in named and b.name not in named:
                continue  # grid neighbours are checked by their spacing
            for ka, sa in enumerate(shapes):
                for kb, sb in enumerate(shapes):
                    Ta, Tb = sa.rest_pose(a.pose), sb.rest_pose(b.pose)
                    if _overlap_aabb(sa.aabb(Ta), sb.aabb(Tb)) and _collide(sa, Ta, sb, Tb):
                        raise SceneError(f"{where}: field placements: objects on placements {a.name!r} and "
                                         f"{b.name!r} would overlap ({shape_names[ka]} and {shape_names[kb]})")


def _overlap_aabb(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all(a[0] <= b[1]) and np.all(b[0] <= a[1]))


def scene_placements(spec: SceneSpec, shapes: list[Shape], shape_names: list[str], obstacles: list[Placed],
                     movables: list[Movable], where: str) -> tuple[list[Placement], list[Placement]]:
    """(usable, excluded) placements of a scene: the grid's, the MoveIt objects' start placements, then the
    named ones, every one checked to hold every object shape clear of the obstacles (see the module)."""
    s = spec.shelf_used
    for k, sh in enumerate(shapes):
        if s is not None and sh.height > s.clearance:
            fld = shape_field(shape_names[k], "height")
            val = sh.height if shape_names[k] == DEFAULT_SHAPE else sh.describe()
            raise SceneError(f"{where}: field {fld}: {val} does not fit under the {s.clearance} m clearance")
    g = spec.grid_used
    usable, excluded = _grid_placements(spec, g, shapes, shape_names, where) if g is not None else ([], [])
    starts = _start_placements(movables, shapes, shelf_boxes(s) + obstacles, where, len(usable))
    named = starts + _named_placements(spec, shapes, obstacles, where, len(usable) + len(starts))
    seen = {p.name for p in usable + excluded}
    for p in named:
        if p.name in seen:
            raise SceneError(f"{where}: field placements: two placements are named {p.name!r}")
        seen.add(p.name)
    usable = usable + named
    _check_clear(usable, shapes, shape_names, obstacles, {p.name for p in named}, where)
    return usable, excluded
