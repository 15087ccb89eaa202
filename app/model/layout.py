"""The editable problem: which objects there are, their shapes and colours, where each stands and each one's goal.

Plain data plus the scene's defaults; the rules about where an object may
stand are in `rules.py`, the editing operations in `editor.py`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from slrs import Placed, Scene
from slrs.drawing import yaw_matrix

NAMED_COLORS: dict[str, tuple[int, int, int]] = {
    "red": (220, 50, 47), "green": (60, 170, 70), "blue": (38, 110, 210), "orange": (240, 140, 20),
    "purple": (150, 80, 190), "teal": (20, 170, 170), "pink": (225, 105, 170), "brown": (140, 90, 50)}


@dataclass
class Layout:
    """Object names, where each stands now (centre, and yaw about the vertical), each one's shape (an index into
    the scene's shapes), goal placement and the placement it stands on."""

    names: list[str]
    centres: dict[str, np.ndarray]
    goals: dict[str, int | None]
    placement_of: dict[str, int | None] = field(default_factory=dict)  # None while off the placement grid
    shapes: dict[str, int] = field(default_factory=dict)  # missing: the scene's first shape
    yaws: dict[str, float] = field(default_factory=dict)  # missing: 0 (a placement's yaw, once dropped on it)

    def others(self, name: str | None) -> np.ndarray:
        """Centres (M, 3) of every object but `name`."""
        rest = [self.centres[n] for n in self.names if n != name]
        return np.array(rest).reshape(-1, 3)

    def arrangement(self) -> dict[str, np.ndarray]:
        """Every object's centre, by name."""
        return {n: self.centres[n] for n in self.names}

    def shape_of(self, name: str | None) -> int:
        return self.shapes.get(name, 0) if name is not None else 0

    def pose_of(self, name: str, centre: np.ndarray | None = None, yaw: float | None = None) -> np.ndarray:
        """The 4x4 pose of object `name` standing at `centre` (default: where it stands) turned by `yaw`."""
        return object_pose(self.centres[name] if centre is None else centre,
                           self.yaws.get(name, 0.0) if yaw is None else yaw)

    def placed(self, scene: Scene, name: str, centre: np.ndarray | None = None, yaw: float | None = None) -> Placed:
        """Object `name` as a placed shape (at `centre` and `yaw` if given)."""
        return Placed(scene.shapes[self.shape_of(name)], self.pose_of(name, centre, yaw), name)

    def others_placed(self, scene: Scene, name: str | None) -> list[Placed]:
        """Every object but `name`, as placed shapes."""
        return [self.placed(scene, n) for n in self.names if n != name]

    def placed_arrangement(self, scene: Scene) -> dict[str, Placed]:
        """Every object as a placed shape, by name (what SPITE is told)."""
        return {n: self.placed(scene, n) for n in self.names}

    def poses(self) -> dict[str, np.ndarray]:
        """Every object's pose (4x4), by name (what is drawn)."""
        return {n: self.pose_of(n) for n in self.names}


def object_pose(centre: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """A 4x4 pose: upright at `centre`, turned by `yaw` about the vertical."""
    T = np.eye(4)
    if yaw != 0.0:
        T[:3, :3] = yaw_matrix(yaw)
    T[:3, 3] = centre
    return T


def layout_on_placements(scene: Scene, names: list[str], start: list[int], goal: list[int | None],
                         shapes: list[int] | None = None) -> Layout:
    """Objects `names` (of scene shapes `shapes`, default Scene.shapes_for) standing on placements `start`
    (indices), with goals `goal` (None: no goal yet)."""
    shapes = scene.shapes_for(list(names)) if shapes is None else [int(s) for s in shapes]
    pl = scene.placements
    return Layout(list(names), {n: scene.object_centres(s)[p] for n, p, s in zip(names, start, shapes)},
                  dict(zip(names, goal)), dict(zip(names, start)), dict(zip(names, shapes)),
                  {n: pl[p].yaw for n, p in zip(names, start)})


def layout_from_scene(scene: Scene) -> Layout:
    """The scene file's problem: its objects on their start placements (or the first ones), their goals if given."""
    names = list(scene.object_names)
    start = scene.start if scene.start is not None else list(range(len(names)))
    goal = scene.goal if scene.goal is not None else [None] * len(names)
    return layout_on_placements(scene, names, list(start), list(goal), list(scene.object_shapes))


def object_colors(scene: Scene, names: list[str]) -> dict[str, tuple[int, int, int]]:
    """Each object's colour: the scene file's `objects.colors`, else its name's colour, else a palette entry."""
    spec = scene.spec.objects
    given = {n: (c[0], c[1], c[2]) for n, c in zip(spec.names, spec.colors or [])}
    palette = list(NAMED_COLORS.values())
    return {n: given.get(n, NAMED_COLORS.get(n, palette[i % len(palette)])) for i, n in enumerate(names)}


def new_object_name(taken: list[str]) -> str:
    """A name for one more object: the first colour name not taken, else obj0, obj1, ..."""
    return next(n for n in (*NAMED_COLORS, *(f"obj{i}" for i in range(100))) if n not in taken)
