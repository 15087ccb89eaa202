"""Side grasps from the front for every placement and object shape, and the reachability data LRS prunes with.

A grasp is a pair of configurations: the pre-grasp (retreated along the
approach) and the grasp itself, found by IK, keeping the scene's safety margin from the static obstacles
and not touching the arm itself, and joined by a short straight joint-space edge
that keeps that margin from the statics and from the grasped object along its
whole motion (slrs.validity.continuous). Each object shape proposes its own side grasps
(`Shape.side_grasps`), so grasps belong to a (placement, shape). For each grasp
we record which other placements an object of each shape would have to occupy
to block it: once with the empty arm (picking) and once carrying the object
(placing). Those tables are what reachability constraints are built from, in
two versions: the whole approach from pre-grasp to grasp (`pick_blockers`,
`place_blockers`), and the grasp configuration alone (`pick_blockers_grasp`,
`place_blockers_grasp`: the paper's reachability constraints, which leave the
approach to motion validation). The second are subsets of the first.

How a grasp holds its object (`held_object`) depends on the shape and on the
object's yaw relative to the approach, reduced by the shape's symmetry: grasps
with equal (shape, held yaw) hold the object the same way, so one can pick what
the other places.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slrs.core.errors import SlrsError
from slrs.core.progress import ProgressFn, no_progress
from slrs.geometry.shapes import SUPPORT_CLEARANCE, Shape
from slrs.geometry.transforms import translation
from slrs.grasping.explain import (
    APPROACH,
    FINGERS,
    HITS,
    JOINT_BOX,
    NO_IK,
    PRE_FAR,
    PRE_IK,
    TOO_WIDE,
    Miss,
    explain_placement,
)
from slrs.grasping.ik import solve_ik
from slrs.model.robot import Robot
from slrs.model.scene import Placement, Scene
from slrs.model.scene_spec import RobotSpec
from slrs.validity.collision import CollisionChecker, Held
from slrs.validity.continuous import MotionChecker

_FIELDS = ("placement", "yaw", "q", "pre_q", "pick_blockers", "place_blockers", "shape", "held_yaw",
           "pick_blockers_grasp", "place_blockers_grasp", "why_missing")


@dataclass
class GraspSet:
    """All grasps of a scene, as parallel arrays (G = grasps, P = placements, S = object shapes)."""

    placement: np.ndarray  # (G,) placement index
    yaw: np.ndarray  # (G,) approach yaw (rad)
    q: np.ndarray  # (G, dof) grasp configuration
    pre_q: np.ndarray  # (G, dof) pre-grasp configuration
    pick_blockers: np.ndarray  # (G, P, S) bool: an object of shape s at p blocks this grasp for the empty arm
    place_blockers: np.ndarray  # (G, P, S) bool: ... while carrying this grasp's object to its placement
    shape: np.ndarray | None = None  # (G,) shape of the grasped object (default all 0)
    held_yaw: np.ndarray | None = None  # (G,) object yaw relative to the approach, reduced (Shape.held_yaw)
    # The same for the grasp configuration alone (the paper's reachability; subsets of the above).
    # Without them (a hand-made GraspSet) the approach tables stand in: never less conservative.
    pick_blockers_grasp: np.ndarray | None = None  # (G, P, S)
    place_blockers_grasp: np.ndarray | None = None  # (G, P, S)
    # (P, S) str: why placement p has no grasp for objects of shape s ("" where it has one; None: not recorded)
    why_missing: np.ndarray | None = None

    def __post_init__(self) -> None:
        G = len(self.placement)
        if self.shape is None:
            self.shape = np.zeros(G, dtype=np.int64)
        if self.held_yaw is None:
            self.held_yaw = np.zeros(G)
        if self.pick_blockers_grasp is None:
            self.pick_blockers_grasp = self.pick_blockers
        if self.place_blockers_grasp is None:
            self.place_blockers_grasp = self.place_blockers
        for k in ("pick_blockers", "place_blockers", "pick_blockers_grasp", "place_blockers_grasp"):
            t = getattr(self, k)
            if t.ndim == 2:  # one object shape
                setattr(self, k, t[:, :, None])

    def tables(self, mode: str) -> tuple[np.ndarray, np.ndarray]:
        """(pick, place) blocker tables for a reachability mode: "approach" or "grasp"."""
        if mode == "grasp":
            assert self.pick_blockers_grasp is not None and self.place_blockers_grasp is not None  # __post_init__
            return self.pick_blockers_grasp, self.place_blockers_grasp
        return self.pick_blockers, self.place_blockers

    def __len__(self) -> int:
        return len(self.placement)

    def of_placement(self, p: int, shape: int | None = None) -> np.ndarray:
        """Grasps of placement p (for objects of one shape, if given), in stored order."""
        if shape is None:
            return np.nonzero(self.placement == p)[0]
        assert self.shape is not None  # set in __post_init__
        return np.nonzero((self.placement == p) & (self.shape == shape))[0]

    def held_key(self, g: int) -> tuple[int, float]:
        """(shape, held yaw) of grasp g: grasps with equal keys hold their object the same way."""
        assert self.shape is not None and self.held_yaw is not None  # set in __post_init__
        return int(self.shape[g]), float(self.held_yaw[g])

    def same_hold(self, g: int) -> np.ndarray:
        """bool (G,): the grasps that hold an object as grasp g does (so can place what g picked)."""
        assert self.shape is not None and self.held_yaw is not None  # set in __post_init__
        return (self.shape == self.shape[g]) & (self.held_yaw == self.held_yaw[g])

    def arrays(self) -> dict[str, np.ndarray]:
        return {f"grasp_{k}": getattr(self, k) for k in _FIELDS if getattr(self, k) is not None}

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> GraspSet:
        return cls(**{k: d[f"grasp_{k}"] for k in _FIELDS if f"grasp_{k}" in d})


def grasp_frame(point: np.ndarray, yaw: float) -> np.ndarray:
    """Target pose of the grasp point: tool z along the horizontal approach, tool y up."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, 0] = [-s, c, 0.0]
    T[:3, 1] = [0.0, 0.0, 1.0]
    T[:3, 2] = [c, s, 0.0]
    T[:3, 3] = point
    return T


def grasp_point_offset(robot: RobotSpec) -> np.ndarray:
    """The grasp frame (4,4) in the tool link's frame: at grasp_offset along the approach axis, its z the
    approach, its x the closing direction, its y their cross product (up, in a side grasp).

    `grasp_frame` poses this frame; with the default axes (approach z, closing x) it is the tool frame
    moved along z."""
    approach, closing = robot.tool_axes()
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = closing, np.cross(approach, closing), approach
    T[:3, 3] = robot.grasp_offset * approach
    return T


def held_object(scene: Scene, shape: int = 0, held_yaw: float = 0.0) -> Held:
    """How a grasped object of shape `shape` sits in the tool frame, for grasps of that held yaw."""
    sh = scene.shapes[shape]
    dz = sh.resting_offset - scene.grasp_height_of(shape)
    # Grasp frame at yaw 0: x = world y, y = world z, z = world x.
    T = np.eye(4)
    T[:3, :3] = grasp_frame(np.zeros(3), 0.0)[:3, :3].T
    if held_yaw != 0.0:
        c, s = np.cos(held_yaw), np.sin(held_yaw)
        T[:3, :3] = T[:3, :3] @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T[:3, 3] = [0.0, dz, 0.0]
    T = grasp_point_offset(scene.spec.robot) @ T
    # The carried object slides on the board it stands on: shrink its collision shape by
    # SUPPORT_CLEARANCE at each end so resting contact is not reported as a collision.
    return Held(sh.shrunk(SUPPORT_CLEARANCE), T)


def home_config(scene: Scene, robot: Robot) -> np.ndarray:
    """The scene's home configuration (default: the middle of the sampling box)."""
    if scene.spec.robot.home is not None:
        return np.asarray(scene.spec.robot.home, dtype=float)
    lo, hi = sampling_bounds(scene, robot)
    return (lo + hi) / 2.0


def sampling_bounds(scene: Scene, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Joint box the roadmap samples from: the scene's, clipped to the URDF limits."""
    spec = scene.spec.robot
    lo = robot.lower if spec.sample_lower is None else np.maximum(robot.lower, spec.sample_lower)
    hi = robot.upper if spec.sample_upper is None else np.minimum(robot.upper, spec.sample_upper)
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def _best(candidates: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return candidates[np.argmin(np.linalg.norm(candidates - ref, axis=1))]


def grip_width(shape: Shape, object_yaw: float, approach_yaw: float) -> float:
    """The object's width across the fingers (horizontal, square to the approach) for a side grasp."""
    return float(2.0 * shape.footprint_half(approach_yaw - object_yaw)[1])


def approach_yaws(scene: Scene, placement: Placement) -> np.ndarray:
    """The scene's grasp yaws at a placement as world angles (rad): measured from the x axis of the surface the
    object stands on (planner.grasp_yaws_frame = "surface"), or from the world's x axis ("world")."""
    yaws = np.deg2rad(np.asarray(scene.spec.planner.grasp_yaws_deg, dtype=float))
    return yaws if scene.spec.planner.grasp_yaws_frame == "world" else yaws + placement.surface_yaw


def compute_grasps(scene: Scene, robot: Robot, checker: CollisionChecker,
                   progress: ProgressFn = no_progress, motion: MotionChecker | None = None) -> GraspSet:
    """IK every (placement, shape, side grasp), keep those whose grasp and approach keep the safety margin
    (the approach in continuous time, by `motion`), and label blockers.

    Where a placement has no grasp for a shape, `why_missing` says why (slrs.grasping.explain); with no
    grasp anywhere the error says it for the placements in turn.
    """
    spec = scene.spec
    if motion is None:
        motion = MotionChecker(checker, spec.planner.safety_margin, scene.support_names(), spec.planner.resolution)
    rows, misses = _search(scene, robot, motion, progress)
    why = missing_reasons(scene, checker, rows, misses)
    if not rows:
        lines = [f"{scene.placements[p].name} ({scene.shape_names[s]}): {text}" for (p, s), text in why.items()]
        shown = "; ".join(lines[:3]) + (f"; and {len(lines) - 3} more" if len(lines) > 3 else "")
        raise SlrsError(f"scene {scene.name!r}: no placement can be grasped: {shown} "
                        "(`slrs build --explain` reports every placement)")
    placement = np.array([r[0] for r in rows])
    approach = np.array([r[1] for r in rows])
    Q = np.stack([r[2] for r in rows])
    PQ = np.stack([r[3] for r in rows])
    shape = np.array([r[4] for r in rows], dtype=np.int64)
    held_yaw = np.array([r[5] for r in rows], dtype=float)
    pick, place, pick_g, place_g = blocker_tables(scene, checker, placement, Q, PQ, progress, shape, held_yaw,
                                                  motion)
    longest = max([len(t) for t in why.values()] + [1])
    missing = np.full((len(scene.placements), len(scene.shapes)), "", dtype=f"<U{min(longest, MAX_WHY)}")
    for (p, s), text in why.items():
        missing[p, s] = text[:MAX_WHY]
    return GraspSet(placement, approach, Q, PQ, pick, place, shape, held_yaw, pick_g, place_g, missing)


MAX_WHY = 1000  # characters kept of each placement's explanation


def explain_grasps(scene: Scene, robot: Robot, checker: CollisionChecker, motion: MotionChecker | None = None,
                   progress: ProgressFn = no_progress) -> list[dict]:
    """The grasp search's account of every placement and shape (what `slrs build --explain` prints): per
    (placement, shape), the grasps kept (their approach yaws, as the scene gives them) or why there is none.

    The same search as `compute_grasps` (same seeds, same grasps), without the blocker tables."""
    if motion is None:
        motion = MotionChecker(checker, scene.planner.safety_margin, scene.support_names(), scene.planner.resolution)
    rows, misses = _search(scene, robot, motion, progress)
    why = missing_reasons(scene, checker, rows, misses)
    out = []
    for p in scene.placements:
        for s in range(len(scene.shapes)):
            yaws = [r[1] for r in rows if r[0] == p.index and r[4] == s]
            if scene.planner.grasp_yaws_frame == "surface":
                yaws = [y - p.surface_yaw for y in yaws]
            out.append({"placement": p.name, "shape": scene.shape_names[s], "grasps": len(yaws),
                        "yaws_deg": [round(float(np.rad2deg(y)), 3) for y in yaws], "why_none": why.get((p.index, s))})
    return out


def missing_reasons(scene: Scene, checker: CollisionChecker, rows: list[tuple],
                    misses: list[Miss]) -> dict[tuple[int, int], str]:
    """For every (placement, shape) without a grasp: why, from the candidates the search refused."""
    have = {(r[0], r[4]) for r in rows}
    by: dict[tuple[int, int], list[Miss]] = {(p.index, s): [] for p in scene.placements
                                              for s in range(len(scene.shapes)) if (p.index, s) not in have}
    for m in misses:
        if (m.placement, m.shape) in by:
            by[(m.placement, m.shape)].append(m)
    return {key: explain_placement(ms, scene, checker) for key, ms in by.items()}


def _search(scene: Scene, robot: Robot, motion: MotionChecker,
            progress: ProgressFn) -> tuple[list[tuple], list[Miss]]:
    """The grasp search: (kept grasps as rows, the refused candidates with why)."""
    spec = scene.spec
    rng = np.random.default_rng(spec.planner.seed)
    lo, hi = sampling_bounds(scene, robot)
    home = home_config(scene, robot)
    tool_offset = grasp_point_offset(spec.robot)
    d = spec.planner.pregrasp_distance
    opening = spec.robot.finger_opening
    rows: list[tuple] = []
    misses: list[Miss] = []
    todo = [(p, s, point, yaw) for p in scene.placements for s, sh in enumerate(scene.shapes)
            for point, yaw in sh.side_grasps(p.pose, approach_yaws(scene, p), scene.grasp_height_of(s))]
    prev: np.ndarray | None = None
    last: tuple[int, int] | None = None
    for done, (p, s, point, yaw) in enumerate(todo, 1):
        progress("grasps", done, len(todo))
        if last != (p.index, s):  # IK seeds from the previous yaw's solution of the same placement and shape
            prev, last = None, (p.index, s)
        width = grip_width(scene.shapes[s], p.yaw, yaw)
        if width > opening:
            misses.append(Miss(p.index, s, yaw, TOO_WIDE, width=width))
            continue
        target = grasp_frame(point, yaw)
        seeds = rng.uniform(lo, hi, (spec.planner.ik_seeds, robot.dof))
        seeds[0] = home
        if prev is not None:
            seeds[1] = prev
        sol = solve_ik(robot, target, seeds, tool_offset)
        if len(sol.q) == 0:
            misses.append(Miss(p.index, s, yaw, NO_IK))
            continue
        inside = sol.q[np.all((sol.q >= lo) & (sol.q <= hi), axis=1)]
        if len(inside) == 0:
            misses.append(Miss(p.index, s, yaw, JOINT_BOX))
            continue
        qs = inside[motion.configs_clear(inside)]
        if len(qs) == 0:
            misses.append(Miss(p.index, s, yaw, HITS, q=inside[np.argmin(np.linalg.norm(inside - home, axis=1))]))
            continue
        # Prefer solutions near home so the roadmap connects grasps through one family of arm poses.
        order = np.argsort(np.linalg.norm(qs - home, axis=1))
        miss: Miss | None = None
        for q in qs[order[:4]]:
            pre_target = target @ translation([0.0, 0.0, -d])
            pre = solve_ik(robot, pre_target, np.vstack([q, q + rng.normal(0, 0.05, (3, robot.dof))]), tool_offset)
            if len(pre.q) == 0:
                miss = miss or Miss(p.index, s, yaw, PRE_IK, q=q)
                continue
            pq = _best(pre.q, q)
            if np.max(np.abs(pq - q)) > 0.6:
                miss = miss or Miss(p.index, s, yaw, PRE_FAR, q=q)
                continue
            if not motion.segments_free(pq, q)[0]:
                miss = miss or Miss(p.index, s, yaw, APPROACH, q=q, pre_q=pq)
                continue
            # The fingers must straddle the object itself, keeping the margin, not run into it.
            if not motion.segments_free(pq, q, [scene.placed(p.index, s)], check_self=False, check_static=False)[0]:
                miss = miss or Miss(p.index, s, yaw, FINGERS, q=q)
                continue
            rows.append((p.index, yaw, q, pq, s, scene.shapes[s].held_yaw(p.yaw, yaw)))
            prev = q
            miss = None
            break
        if miss is not None:
            misses.append(miss)
    return rows, misses


def blocker_tables(scene: Scene, checker: CollisionChecker, placement: np.ndarray, Q: np.ndarray,
                   PQ: np.ndarray, progress: ProgressFn = no_progress, shape: np.ndarray | None = None,
                   held_yaw: np.ndarray | None = None,
                   motion: MotionChecker | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(G, P, S) tables: does an object of shape s at placement p come within the safety margin of grasp g's
    approach (its whole motion, in continuous time, by `motion`)?

    Picking: the empty arm's approach. Placing: also the approach carrying grasp g's object.
    Returned twice: for the whole approach (pick, place), and for its last configuration, the
    grasp itself (pick, place: the "grasp" reachability mode). The grasp is where the approach
    ends, so the second are subsets of the first.
    """
    res = scene.planner.resolution
    mc = motion if motion is not None else MotionChecker(checker, scene.planner.safety_margin,
                                                         scene.support_names(), res)
    G, P, S = len(Q), len(scene.placements), len(scene.shapes)
    shape = np.zeros(G, np.int64) if shape is None else shape
    held_yaw = np.zeros(G) if held_yaw is None else held_yaw
    kinds: dict[tuple[int, float], list[int]] = {}
    for g in range(G):
        kinds.setdefault((int(shape[g]), float(held_yaw[g])), []).append(g)
    helds = [(np.array(gs), held_object(scene, *key)) for key, gs in kinds.items()]
    pick, place = np.zeros((G, P, S), dtype=bool), np.zeros((G, P, S), dtype=bool)
    pick_g, place_g = np.zeros((G, P, S), dtype=bool), np.zeros((G, P, S), dtype=bool)

    def clear(q: np.ndarray, obj: list, held: Held | None = None) -> np.ndarray:
        return mc.configs_clear(q, obj, held, check_self=False, check_static=False)

    def free(a: np.ndarray, b: np.ndarray, obj: list, held: Held | None = None) -> np.ndarray:
        return mc.segments_free(a, b, obj, held, check_self=False, check_static=False)

    for p in range(P):
        progress("reachability", p + 1, P)
        gi = np.nonzero(placement != p)[0]
        if len(gi) == 0:
            continue
        for s in range(S):
            obj = [scene.placed(p, s)]
            pick_g[gi, p, s] = ~clear(Q[gi], obj)
            pick[gi, p, s] = pick_g[gi, p, s] | ~free(PQ[gi], Q[gi], obj)
            for gs, held in helds:
                h = gs[placement[gs] != p]
                if len(h) == 0:
                    continue
                place_g[h, p, s] = pick_g[h, p, s] | ~clear(Q[h], obj, held)
                carry = ~free(PQ[h], Q[h], obj, held)
                place[h, p, s] = pick[h, p, s] | place_g[h, p, s] | carry
    return pick, place, pick_g, place_g
