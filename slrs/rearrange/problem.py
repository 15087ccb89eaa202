"""A rearrangement problem: which objects stand where at the start, and where they must end.

Placements are indices into the scene's usable placements, and each object has
one of the scene's object shapes (an index into `scene.shapes`). Only placements
with at least one grasp for the object's shape can take part (an object nobody
can grasp can never be moved, and a goal nobody can reach can never be filled),
so every way of making a problem checks that, and names the offending placement
when it fails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slrs.core.errors import SlrsError
from slrs.geometry.shapes import Placed
from slrs.model.scene import Scene
from slrs.workspace import Workspace


class ProblemError(SlrsError):
    """A start/goal specification that cannot describe a rearrangement."""


@dataclass(frozen=True)
class Problem:
    """Objects `names[i]` of shape `shapes[i]` start on placement `start[i]` and must end on `goal[i]`."""

    scene: Scene
    names: tuple[str, ...]
    start: tuple[int, ...]
    goal: tuple[int, ...]
    shapes: tuple[int, ...] = ()  # empty: every object has shape 0

    def __post_init__(self) -> None:
        if len(self.shapes) != len(self.names):
            object.__setattr__(self, "shapes", (0,) * len(self.names))

    @property
    def n(self) -> int:
        return len(self.names)

    def placed(self, i: int, placement: int) -> Placed:
        """Object i standing on a placement, as a placed shape (for collision checks)."""
        return self.scene.placed(placement, self.shapes[i], self.names[i])

    def placement_names(self, arrangement: tuple[int, ...]) -> list[str]:
        return [self.scene.placements[p].name for p in arrangement]

    def describe(self) -> str:
        s, g = self.placement_names(self.start), self.placement_names(self.goal)
        return ", ".join(f"{n}: {a} -> {b}" for n, a, b in zip(self.names, s, g))

    def to_dict(self) -> dict:
        return {"scene": self.scene.name, "objects": list(self.names),
                "start": self.placement_names(self.start), "goal": self.placement_names(self.goal)}


def usable_placements(ws: Workspace, shapes: list[int] | tuple[int, ...] | None = None) -> np.ndarray:
    """Placement indices that have at least one grasp (for every one of `shapes`, if given), sorted."""
    g = ws.grasps
    if shapes is None:
        return np.unique(g.placement)
    out = None
    for s in set(int(x) for x in shapes):
        mine = set(np.unique(g.placement[g.shape == s]).tolist())
        out = mine if out is None else out & mine
    return np.array(sorted(out or []), dtype=int)


def _check(ws: Workspace, names: list[str], start: list[int], goal: list[int],
           shapes: list[int] | None = None) -> Problem:
    scene = ws.scene
    if not names:
        raise ProblemError(f"scene {scene.name!r}: a problem needs at least one object")
    if len(set(names)) != len(names):
        raise ProblemError(f"scene {scene.name!r}: duplicate object names in {names}")
    shapes = scene.shapes_for(names) if shapes is None else [int(s) for s in shapes]
    if len(shapes) != len(names) or any(not 0 <= s < len(scene.shapes) for s in shapes):
        raise ProblemError(f"scene {scene.name!r}: object shapes {shapes} are not one of the scene's "
                           f"{len(scene.shapes)} shapes for each of {names}")
    for what, idx in (("start", start), ("goal", goal)):
        if len(idx) != len(names):
            raise ProblemError(f"scene {scene.name!r}: {len(idx)} {what} placements for {len(names)} objects ({names})")
        seen: dict[int, str] = {}
        for name, p, s in zip(names, idx, shapes):
            pname = scene.placements[p].name
            if p in seen:
                raise ProblemError(f"scene {scene.name!r}: {what} placement {pname!r} given to both "
                                   f"{seen[p]!r} and {name!r}")
            seen[p] = name
            graspable = set(usable_placements(ws, [s]).tolist())
            if p not in graspable:
                kind = "" if len(scene.shapes) == 1 else f" for its shape ({scene.shapes[s].describe()})"
                raise ProblemError(f"scene {scene.name!r}: {what} placement {pname!r} of {name!r} has no grasp{kind} "
                                   f"(usable: {', '.join(scene.placements[q].name for q in sorted(graspable))})")
    return Problem(scene, tuple(names), tuple(int(p) for p in start), tuple(int(p) for p in goal), tuple(shapes))


def _indices(scene: Scene, placement_names: list[str], what: str) -> list[int]:
    by_name = {p.name: p.index for p in scene.placements}
    out = []
    for name in placement_names:
        if name not in by_name:
            excluded = {p.name for p in scene.excluded}
            why = "is excluded in this scene" if name in excluded else "is not a placement of this scene"
            raise ProblemError(f"scene {scene.name!r}: {what} placement {name!r} {why} "
                               f"(placements: {', '.join(by_name)})")
        out.append(by_name[name])
    return out


def default_names(scene: Scene, n: int) -> list[str]:
    """The scene's object names if there are enough of them, else obj0, obj1, ..."""
    names = list(scene.object_names)
    return names[:n] if len(names) >= n else [f"obj{i}" for i in range(n)]


def problem_from_names(ws: Workspace, start: list[str], goal: list[str], names: list[str] | None = None,
                       shapes: list[int] | None = None) -> Problem:
    """A problem from placement names such as ['r0c1', 'r1c3'] (shapes: by name, see Scene.shapes_for)."""
    if len(start) != len(goal):
        raise ProblemError(f"scene {ws.scene.name!r}: {len(start)} start placements but {len(goal)} goal placements")
    names = default_names(ws.scene, len(start)) if names is None else list(names)
    return _check(ws, names, _indices(ws.scene, start, "start"), _indices(ws.scene, goal, "goal"), shapes)


def problem_from_scene(ws: Workspace) -> Problem:
    """The problem written in the scene file ([objects] start and goal)."""
    scene = ws.scene
    if scene.start is None or scene.goal is None:
        where = scene.path or scene.name
        raise ProblemError(f"{where}: fields objects.start and objects.goal are needed to plan "
                           "without --seed or --start/--goal")
    return _check(ws, list(scene.object_names), list(scene.start), list(scene.goal), list(scene.object_shapes))


def random_problem(ws: Workspace, n_objects: int, seed: int, names: list[str] | None = None,
                   shapes: list[int] | None = None) -> Problem:
    """Distinct random starts and distinct random goals among the placements graspable for every object's shape.

    Every object has to move (goal != start), so a trial's plan has at least n actions.
    Shapes default to the scene objects' (see Scene.shapes_for).
    """
    if n_objects >= 1:
        names = default_names(ws.scene, n_objects) if names is None else list(names)
        shapes = ws.scene.shapes_for(names) if shapes is None else list(shapes)
    usable = usable_placements(ws, shapes)
    if n_objects < 1 or n_objects > len(usable):
        raise ProblemError(f"scene {ws.scene.name!r}: cannot place {n_objects} objects "
                           f"on {len(usable)} graspable placements")
    if n_objects == 1 and len(usable) == 1:
        raise ProblemError(f"scene {ws.scene.name!r}: one graspable placement leaves nowhere to move to")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed <= 2**32 - 1:
        raise ProblemError(f"scene {ws.scene.name!r}: seed must be an integer in 0..{2**32 - 1}, not {seed!r}")
    rng = np.random.default_rng(seed)
    start = rng.choice(usable, n_objects, replace=False)
    while True:
        goal = rng.choice(usable, n_objects, replace=False)
        if np.all(goal != start):
            break
    return _check(ws, list(names or []), start.tolist(), goal.tolist(), shapes)
