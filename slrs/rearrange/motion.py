"""The motion layer: does one pick-and-place action have collision-free roadmap motions?

An action moves object o from placement a to placement b in three motions:

- transit: the empty arm from its current roadmap node to a free pick grasp's
  pre-grasp, then straight in to the grasp;
- transfer: carrying o (held as its pick grasp holds it) back to the pre-grasp, across the roadmap to a
  free place grasp's pre-grasp at b, and in to that grasp;
- retreat: the empty arm back out to the place pre-grasp, where it waits.

Each roadmap path is found by a `PathFinder` and checked against the objects as
they stand at that step, in continuous time and keeping the scene's safety margin
(ws.motion). Two finders share this interface, and both
run the one lazy loop of slrs.roadmap.lazy: `LazyRoadmap` (LRS: shortest path,
exact-check its edges, drop the failures, search again) and `SpitePaths` (sLRS:
SPITE's `validate_path`, which exact-checks only the edges SPITE cannot already
prove valid). All exact edge checks of one solver go through one `EdgeValidator`,
which counts them.

The empty arm's roadmap edges are known free of the shelf and of itself, so
only the movable objects are checked; with an object in the gripper the edge is
checked against everything, because the roadmap never saw the held object.
Every object is checked with its own shape at its placed pose; the carried one
is held as its pick grasp holds it (`Workspace.held_of`), and only place grasps
that hold it the same way can put it down.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Protocol

import numpy as np

from slrs.core.errors import SlrsError
from slrs.geometry.shapes import Placed
from slrs.rearrange.constraints import Arrangement, Reachability
from slrs.rearrange.problem import Problem
from slrs.roadmap.lazy import EdgeMarks, EdgeValidator, lazy_shortest_path
from slrs.validity.collision import Held
from slrs.validity.interpolation import interpolate
from slrs.workspace import Workspace

if TYPE_CHECKING:
    from slrs.spite.labels import Spite


class MotionKind(StrEnum):
    """The three motions of an action (the plan file's `kind` values)."""

    TRANSIT = "transit"
    TRANSFER = "transfer"
    RETREAT = "retreat"


TRANSIT, TRANSFER, RETREAT = MotionKind.TRANSIT, MotionKind.TRANSFER, MotionKind.RETREAT


class BudgetExceeded(SlrsError):
    """The query's time budget ran out in the middle of motion validation."""


@dataclass
class Motion:
    """One arm motion: the roadmap nodes it follows and the dense joint path along them."""

    kind: MotionKind
    nodes: list[int]
    path: np.ndarray  # (W, dof), consecutive waypoints at most the roadmap resolution apart
    held: str | None  # name of the carried object, or None
    raw_path: np.ndarray | None = None  # the roadmap's path, when `path` is its post-processed version


@dataclass
class ActionMotions:
    """A validated action: o from placement a to b, with its grasps and motions."""

    obj: int
    from_p: int
    to_p: int
    pick_grasp: int
    place_grasp: int
    motions: list[Motion]

    @property
    def end_node(self) -> int:
        return self.motions[-1].nodes[-1]


def dense_path(nodes_q: np.ndarray, resolution: float) -> np.ndarray:
    """Waypoints through configurations (K, dof), no joint moving more than `resolution` per step."""
    if len(nodes_q) == 1:
        return nodes_q.copy()
    parts = [interpolate(nodes_q[i], nodes_q[i + 1], resolution)[:-1] for i in range(len(nodes_q) - 1)]
    return np.vstack(parts + [nodes_q[-1:]])


def placed_objects(ws: Workspace, names: tuple[str, ...] | list[str], shapes: tuple[int, ...] | list[int] | None,
                   arr: Arrangement, skip: int | None = None) -> list[Placed]:
    """Objects `names` (of scene shapes `shapes`, default Scene.shapes_for) standing in arrangement `arr`,
    except object `skip`: each its shape at its placed pose."""
    scene = ws.scene
    shapes = scene.shapes_for(list(names)) if shapes is None else shapes
    return [Placed(scene.shapes[s], scene.object_pose(p, s), n)
            for j, (n, s, p) in enumerate(zip(names, shapes, arr)) if j != skip]


def obstacles(ws: Workspace, problem: Problem | None, arr: Arrangement, skip: int | None = None) -> list[Placed]:
    """The objects of `problem` standing in arrangement `arr`, except object `skip` (without a problem: the
    scene's first shape for all)."""
    if problem is None:
        return placed_objects(ws, [""] * len(arr), [0] * len(arr), arr, skip)
    return placed_objects(ws, problem.names, problem.shapes, arr, skip)


class PathFinder(Protocol):
    """A roadmap path from node a to node b that is collision-free among `arr` (minus `skip`).

    held: False for the empty arm, or how the arm holds the carried object (True: ws.held).
    `searches` counts the roadmap searches it has run; exact checks are counted by its validator.
    """

    searches: int

    def find(self, a: int, b: int, arr: Arrangement, skip: int | None, held: bool | Held,
             deadline: float) -> list[int] | None:
        ...

    def edge_free(self, u: int, v: int, arr: Arrangement, skip: int | None, held: bool | Held) -> bool:
        """Is the straight motion u -> v (a grasp's approach) free among the objects of arr but `skip`?"""
        ...


def _deadline_check(deadline: float) -> Callable[[], None]:
    def check() -> None:
        if time.perf_counter() > deadline:
            raise BudgetExceeded("time budget exhausted during motion validation")
    return check


class LazyRoadmap:
    """LRS's lazy search: shortest roadmap path, exact-check it, remove failed edges, repeat.

    At most `max_searches` searches per query (LRS's per-query budget; None: until a path checks
    free or none is left). A query that stops at that limit while the roadmap still has an
    unchecked path is not a proof that no path exists: `limited` counts those, so that the
    motion layer labels the failure as a search limit (SpitePaths searches until it knows).
    """

    def __init__(self, ws: Workspace, validator: EdgeValidator, max_searches: int | None = 60,
                 problem: Problem | None = None) -> None:
        self.ws = ws
        self.problem = problem
        self.validator = validator
        self.max_searches = max_searches
        self.searches = 0
        self.limited = 0  # queries that gave up at max_searches with a path still unchecked
        self._lengths = ws.roadmap.lengths

    def find(self, a: int, b: int, arr: Arrangement, skip: int | None, held: bool | Held,
             deadline: float) -> list[int] | None:
        if a == b:
            return [a]
        objects = obstacles(self.ws, self.problem, arr, skip)
        marks = EdgeMarks.fresh(self._lengths)  # per query: the objects differ from one query to the next
        res = lazy_shortest_path(self.ws.roadmap, a, b, weights=lambda: marks.weights, known_free=lambda: marks.known,
                                 check=lambda edges: self.validator.edges_free(edges, objects, held),
                                 record=marks.record, max_searches=self.max_searches,
                                 before_search=_deadline_check(deadline))
        self.searches += res.searches
        if (res.nodes is None and self.max_searches is not None and res.searches >= self.max_searches
                and self.ws.roadmap.shortest_path(a, b, marks.weights) is not None):
            self.limited += 1
        return res.nodes

    def edge_free(self, u: int, v: int, arr: Arrangement, skip: int | None, held: bool | Held) -> bool:
        """An exact check (LRS knows nothing in advance)."""
        return _exact_edge_free(self.ws, self.validator, self.problem, u, v, arr, skip, held)


def _exact_edge_free(ws: Workspace, validator: EdgeValidator, problem: Problem | None, u: int, v: int,
                     arr: Arrangement, skip: int | None, held: bool | Held) -> bool:
    return bool(validator.pairs_free(np.array([[u, v]]), obstacles(ws, problem, arr, skip), held)[0])


class SpitePaths:
    """sLRS's semi-lazy validation: SPITE labels the roadmap; only UNKNOWN edges are exact-checked."""

    def __init__(self, ws: Workspace, problem: Problem, spite: Spite, validator: EdgeValidator) -> None:
        self.ws = ws
        self.problem = problem
        self.spite = spite
        self.validator = validator
        self.searches = 0

    def find(self, a: int, b: int, arr: Arrangement, skip: int | None, held: bool | Held,
             deadline: float) -> list[int] | None:
        _deadline_check(deadline)()
        if a == b:
            return [a]
        arrange_spite(self.ws, self.spite, self.problem.names, arr, skip, self.problem.shapes)
        res = self.spite.validate_path(a, b, self.validator, held=held)
        self.searches += res.searches
        return res.nodes

    def edge_free(self, u: int, v: int, arr: Arrangement, skip: int | None, held: bool | Held) -> bool:
        """SPITE's labels first (and its memory of exact results); an exact check only if they do not know."""
        e = self.ws.roadmap.edge_index.get((min(u, v), max(u, v)))
        if e is None:
            return _exact_edge_free(self.ws, self.validator, self.problem, u, v, arr, skip, held)
        arrange_spite(self.ws, self.spite, self.problem.names, arr, skip, self.problem.shapes)
        return bool(self.spite.edges_free([e], self.validator, held)[0])


def arrange_spite(ws: Workspace, spite: Spite, names: tuple[str, ...] | list[str], arr: Arrangement,
                  skip: int | None = None, shapes: tuple[int, ...] | list[int] | None = None) -> None:
    """Put SPITE's objects (named `names`, of scene shapes `shapes`, default Scene.shapes_for) where `arr`
    has them, leaving out object `skip` (a carried one)."""
    spite.set_arrangement({o.name: o for o in placed_objects(ws, names, shapes, arr, skip)})


class MotionStage(StrEnum):
    """Where an action's motion search gave up."""

    NO_PICK_GRASP = "pick grasp"  # every pick grasp is blocked by the other objects
    NO_PLACE_GRASP = "place grasp"  # every place grasp is blocked
    TRANSIT = "transit"  # no collision-free transit with any free pick grasp
    TRANSFER = "transfer"  # transits exist, but no transfer (and retreat) with any free place grasp


@dataclass
class MotionFailure:
    """Why an action has no motion: the stage that failed, and a sentence naming the object."""

    stage: MotionStage
    reason: str
    search_limited: bool = False  # a roadmap search gave up at its limit: not proved infeasible


@dataclass
class MotionLayer:
    """Plans and validates single actions with one PathFinder and one EdgeValidator; shared by LRS and sLRS.

    It counts the actions it validated and the seconds it spent; the validator counts exact
    edge checks and the finder roadmap searches.
    """

    ws: Workspace
    problem: Problem
    reach: Reachability
    finder: PathFinder
    validator: EdgeValidator
    commit_pick: bool = False  # LRS's validation: keep the first pick grasp whose transit works (see move)
    actions: int = 0
    seconds: float = 0.0

    def _motion(self, kind: MotionKind, nodes: list[int], held: str | None) -> Motion:
        Q = self.ws.roadmap.nodes[nodes]
        return Motion(kind, list(nodes), dense_path(Q, self.ws.roadmap.resolution), held)

    def _edge_ok(self, u: int, v: int, arr: Arrangement, skip: int | None, held: bool | Held) -> bool:
        return self.finder.edge_free(u, v, arr, skip, held)

    def transit(self, robot: int, arr: Arrangement, g: int, deadline: float) -> list[int] | None:
        """Empty arm: robot node -> pre-grasp of g -> grasp of g, among all objects in arr."""
        rm = self.ws.roadmap
        pre, gr = int(rm.pregrasp_node[g]), int(rm.grasp_node[g])
        path = self.finder.find(robot, pre, arr, None, False, deadline)
        if path is None or not self._edge_ok(pre, gr, arr, None, False):
            return None
        return path + [gr]

    def transfer(self, o: int, arr: Arrangement, g: int, g2: int, deadline: float) -> list[int] | None:
        """Carrying o as grasp g holds it: grasp g -> its pre-grasp -> pre-grasp of g2 -> grasp g2, among the others."""
        rm = self.ws.roadmap
        gr, pre = int(rm.grasp_node[g]), int(rm.pregrasp_node[g])
        pre2, gr2 = int(rm.pregrasp_node[g2]), int(rm.grasp_node[g2])
        held = self.ws.held_of(g)
        if not self._edge_ok(gr, pre, arr, o, held):
            return None
        path = self.finder.find(pre, pre2, arr, o, held, deadline)
        if path is None or not self._edge_ok(pre2, gr2, arr, o, held):
            return None
        return [gr] + path + [gr2]

    def move(self, arr: Arrangement, robot: int, o: int, to: int, deadline: float,
             prefer: tuple[int, int] | None = None) -> ActionMotions | MotionFailure:
        """Validate moving object o from arr[o] to placement `to`, the arm starting at roadmap node `robot`.

        Grasp pairs are tried in stored order (a preferred pair first); the first that yields all
        three motions wins. With `commit_pick` (the "grasp" reachability mode, the paper's regime)
        validation commits, as the original LRS's does, to the first pick grasp whose transit
        works (the preferred one first): if no place grasp then gives a transfer and retreat, the
        action fails, without going back to another pick grasp.
        """
        t0 = time.perf_counter()
        self.actions += 1
        limited = getattr(self.finder, "limited", 0)
        try:
            res = self._move(arr, robot, o, to, deadline, prefer)
        finally:
            self.seconds += time.perf_counter() - t0
        if isinstance(res, MotionFailure) and getattr(self.finder, "limited", 0) > limited:
            cap = getattr(self.finder, "max_searches", None)
            res = MotionFailure(res.stage, f"{res.reason} (search limit: a roadmap search stopped after {cap} "
                                           f"searches, so the motion is not proved infeasible)", True)
        return res

    def _move(self, arr: Arrangement, robot: int, o: int, to: int, deadline: float,
              prefer: tuple[int, int] | None) -> ActionMotions | MotionFailure:
        picks = _preferred(self.reach.object_grasps(o, arr[o], arr), None if prefer is None else prefer[0])
        places = _preferred(self.reach.object_grasps(o, to, arr, carrying=True), None if prefer is None else prefer[1])
        name = self.problem.names[o]
        if len(picks) == 0:
            return MotionFailure(MotionStage.NO_PICK_GRASP, f"no free pick grasp for {name}")
        if len(places) == 0:
            return MotionFailure(MotionStage.NO_PLACE_GRASP, f"no free place grasp for {name}")
        after = tuple(to if j == o else p for j, p in enumerate(arr))
        transit_ok = False
        for g in picks:
            t_nodes = self.transit(robot, arr, int(g), deadline)
            if t_nodes is None:
                continue
            transit_ok = True
            same = self.ws.grasps.same_hold(int(g))
            for g2 in places:
                if not same[g2]:
                    continue  # this place grasp would hold the object another way
                c_nodes = self.transfer(o, arr, int(g), int(g2), deadline)
                if c_nodes is None:
                    continue
                rm = self.ws.roadmap
                gr2, pre2 = int(rm.grasp_node[g2]), int(rm.pregrasp_node[g2])
                if not self._edge_ok(gr2, pre2, after, None, False):
                    continue
                motions = [self._motion(TRANSIT, t_nodes, None), self._motion(TRANSFER, c_nodes, name),
                           self._motion(RETREAT, [gr2, pre2], None)]
                return ActionMotions(o, arr[o], to, int(g), int(g2), motions)
            if self.commit_pick:
                return MotionFailure(MotionStage.TRANSFER, f"no collision-free transfer for {name} from the pick "
                                                           f"grasp its transit reached (committed, as LRS does)")
        stage = MotionStage.TRANSFER if transit_ok else MotionStage.TRANSIT
        return MotionFailure(stage, f"no collision-free {stage} for {name} with any of its free grasps")


def _preferred(grasps: np.ndarray, first: int | None) -> np.ndarray:
    if first is None or first not in grasps:
        return grasps
    return np.concatenate([[first], grasps[grasps != first]])


def _motion_free(ws: Workspace, P: np.ndarray, objects: list[Placed], held: Held | None) -> np.ndarray:
    """Per straight segment of a waypoint path (one entry for a single waypoint): free in continuous time,
    keeping the safety margin."""
    return ws.motion.path_segments_free(P, objects, held)


def verify_actions(ws: Workspace, problem: Problem, actions: list[ActionMotions]) -> list[str]:
    """Re-check a whole plan along its dense paths in continuous time; an empty list means free.

    Independent of how the motions were found: every straight segment between waypoints is
    checked (ws.motion: its whole motion, keeping the safety margin) against the statics,
    the arm itself and the objects as they stand at that step (with the carried object in
    the gripper during transfers), and the waypoints must be dense, continuous from home,
    and start/end at grasps of the right placements.
    """
    rm, g = ws.roadmap, ws.grasps
    res = rm.resolution
    arr = list(problem.start)
    q_prev = rm.nodes[rm.home_node]
    errors: list[str] = []
    for k, act in enumerate(actions):
        name = problem.names[act.obj]
        where = f"action {k + 1} ({name})"
        if arr[act.obj] != act.from_p:
            errors.append(f"{where}: starts from placement {act.from_p} but the object stands on {arr[act.obj]}")
        if g.placement[act.pick_grasp] != act.from_p or g.placement[act.place_grasp] != act.to_p:
            errors.append(f"{where}: grasps do not belong to its placements")
        if (g.held_key(act.pick_grasp)[0] != problem.shapes[act.obj]
                or g.held_key(act.pick_grasp) != g.held_key(act.place_grasp)):
            errors.append(f"{where}: its grasps are not both grasps of its shape holding it the same way")
        if act.to_p in [p for j, p in enumerate(arr) if j != act.obj]:
            errors.append(f"{where}: placement {act.to_p} is occupied")
        ends = {TRANSIT: g.q[act.pick_grasp], TRANSFER: g.q[act.place_grasp], RETREAT: g.pre_q[act.place_grasp]}
        for m in act.motions:
            P = m.path
            if np.max(np.abs(P[0] - q_prev)) > 1e-9:
                errors.append(f"{where}: {m.kind} does not start where the arm is")
            if len(P) > 1 and np.max(np.abs(np.diff(P, axis=0))) > res + 1e-9:
                errors.append(f"{where}: {m.kind} has waypoints more than {res} rad apart")
            if np.max(np.abs(P[-1] - ends[m.kind])) > 1e-9:
                errors.append(f"{where}: {m.kind} does not end at its grasp configuration")
            carrying = m.kind == TRANSFER
            objects = obstacles(ws, problem, tuple(arr), act.obj if carrying else None)
            free = _motion_free(ws, P, objects, ws.held_of(act.pick_grasp) if carrying else None)
            if not free.all():
                i = int(np.argmin(free))
                errors.append(f"{where}: {m.kind} is not free between waypoints {i} and {i + 1} of {len(P)} "
                              f"(continuous-time, safety margin {ws.motion.margin} m)")
            q_prev = P[-1]
            if carrying:
                arr[act.obj] = act.to_p
    if tuple(arr) != tuple(problem.goal):
        errors.append("the plan does not end in the goal arrangement")
    return errors
