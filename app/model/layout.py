"""The editable problem: which objects there are, their colours, where each stands and each one's goal.

Plain data plus the scene's defaults; the rules about where an object may
stand are in `rules.py`, the editing operations in `editor.py`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from slrs import Scene

NAMED_COLORS: dict[str, tuple[int, int, int]] = {
    "red": (220, 50, 47), "green": (60, 170, 70), "blue": (38, 110, 210), "orange": (240, 140, 20),
    "purple": (150, 80, 190), "teal": (20, 170, 170), "pink": (225, 105, 170), "brown": (140, 90, 50)}


@dataclass
class Layout:
    """Object names, where each stands now (centre), each one's goal placement and the placement it stands on."""

    names: list[str]
    centres: dict[str, np.ndarray]
    goals: dict[str, int | None]
    placement_of: dict[str, int | None] = field(default_factory=dict)  # None while off the placement grid

    def others(self, name: str | None) -> np.ndarray:
        """Centres (M, 3) of every object but `name`."""
        rest = [self.centres[n] for n in self.names if n != name]
        return np.array(rest).reshape(-1, 3)

    def arrangement(self) -> dict[str, np.ndarray]:
        """Every object's centre, by name (what SPITE is told)."""
        return {n: self.centres[n] for n in self.names}


def layout_on_placements(scene: Scene, names: list[str], start: list[int], goal: list[int | None]) -> Layout:
    """Objects `names` standing on placements `start` (indices), with goals `goal` (None: no goal yet)."""
    centres = scene.object_centres()
    return Layout(list(names), {n: centres[p].copy() for n, p in zip(names, start)},
                  dict(zip(names, goal)), dict(zip(names, start)))


def layout_from_scene(scene: Scene) -> Layout:
    """The scene file's problem: its objects on their start placements (or the first ones), their goals if given."""
    names = list(scene.object_names)
    start = scene.start if scene.start is not None else list(range(len(names)))
    goal = scene.goal if scene.goal is not None else [None] * len(names)
    return layout_on_placements(scene, names, list(start), list(goal))


def object_colors(scene: Scene, names: list[str]) -> dict[str, tuple[int, int, int]]:
    """Each object's colour: the scene file's `objects.colors`, else its name's colour, else a palette entry."""
    spec = scene.spec.objects
    given = {n: tuple(c) for n, c in zip(spec.names, spec.colors or [])}
    palette = list(NAMED_COLORS.values())
    return {n: given.get(n, NAMED_COLORS.get(n, palette[i % len(palette)])) for i, n in enumerate(names)}  # type: ignore[misc]


def new_object_name(taken: list[str]) -> str:
    """A name for one more object: the first colour name not taken, else obj0, obj1, ..."""
    return next(n for n in (*NAMED_COLORS, *(f"obj{i}" for i in range(100))) if n not in taken)
