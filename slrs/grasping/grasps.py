"""Side grasps from the front for every placement, and the reachability data LRS prunes with.

A grasp is a pair of configurations: the pre-grasp (retreated along the
approach) and the grasp itself, found by IK, checked against the shelf and
the arm itself, and joined by a short straight joint-space edge. For each
grasp we record which other placements an object would have to occupy to
block it: once with the empty arm (picking) and once carrying the object
(placing). Those tables are what reachability constraints are built from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slrs.core.errors import SlrsError
from slrs.core.progress import ProgressFn, no_progress
from slrs.geometry.shapes import Cylinder
from slrs.geometry.transforms import translation
from slrs.grasping.ik import solve_ik
from slrs.model.robot import Robot
from slrs.model.scene import Scene
from slrs.validity.collision import CollisionChecker, Held
from slrs.validity.interpolation import interpolate

SUPPORT_CLEARANCE = 0.002  # m


@dataclass
class GraspSet:
    """All grasps of a scene, as parallel arrays (G = number of grasps, P = placements)."""

    placement: np.ndarray  # (G,) placement index
    yaw: np.ndarray  # (G,) approach yaw (rad)
    q: np.ndarray  # (G, dof) grasp configuration
    pre_q: np.ndarray  # (G, dof) pre-grasp configuration
    pick_blockers: np.ndarray  # (G, P) bool: an object at p blocks this grasp for the empty arm
    place_blockers: np.ndarray  # (G, P) bool: ... while carrying the object to its placement

    def __len__(self) -> int:
        return len(self.placement)

    def of_placement(self, p: int) -> np.ndarray:
        return np.nonzero(self.placement == p)[0]

    def arrays(self) -> dict[str, np.ndarray]:
        return {f"grasp_{k}": getattr(self, k) for k in ("placement", "yaw", "q", "pre_q", "pick_blockers", "place_blockers")}

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> "GraspSet":
        return cls(**{k: d[f"grasp_{k}"] for k in ("placement", "yaw", "q", "pre_q", "pick_blockers", "place_blockers")})


def grasp_frame(point: np.ndarray, yaw: float) -> np.ndarray:
    """Target pose of the grasp point: tool z along the horizontal approach, tool y up."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, 0] = [-s, c, 0.0]
    T[:3, 1] = [0.0, 0.0, 1.0]
    T[:3, 2] = [c, s, 0.0]
    T[:3, 3] = point
    return T


def held_object(scene: Scene) -> Held:
    """How a grasped cylinder sits in the tool frame (the same for every side grasp)."""
    off = scene.spec.robot.grasp_offset
    dz = scene.cylinder.height / 2.0 - scene.grasp_height
    # Tool frame at yaw 0: x = world y, y = world z, z = world x.
    T = np.eye(4)
    T[:3, :3] = grasp_frame(np.zeros(3), 0.0)[:3, :3].T
    T[:3, 3] = [0.0, dz, off]
    # The carried object slides on the board it stands on: shrink its collision cylinder by
    # SUPPORT_CLEARANCE at each end so resting contact is not reported as a collision.
    h = scene.cylinder.height - 2 * SUPPORT_CLEARANCE
    return Held(Cylinder(scene.cylinder.radius, h), T)


def home_config(scene: Scene, robot: Robot) -> np.ndarray:
    """The scene's home configuration (default: the middle of the sampling box)."""
    if scene.spec.robot.home is not None:
        return np.asarray(scene.spec.robot.home, dtype=float)
    lo, hi = sampling_bounds(scene, robot)
    return (lo + hi) / 2.0


def sampling_bounds(scene: Scene, robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """Joint box the roadmap samples from: the scene's, clipped to the URDF limits."""
    lo = robot.lower if scene.spec.robot.sample_lower is None else np.maximum(robot.lower, scene.spec.robot.sample_lower)
    hi = robot.upper if scene.spec.robot.sample_upper is None else np.minimum(robot.upper, scene.spec.robot.sample_upper)
    return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)


def _best(candidates: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return candidates[np.argmin(np.linalg.norm(candidates - ref, axis=1))]


def compute_grasps(scene: Scene, robot: Robot, checker: CollisionChecker,
                   progress: ProgressFn = no_progress) -> GraspSet:
    """IK every (placement, yaw) side grasp, keep the collision-free ones, and label blockers."""
    spec = scene.spec
    rng = np.random.default_rng(spec.planner.seed)
    lo, hi = sampling_bounds(scene, robot)
    home = home_config(scene, robot)
    tool_offset = translation([0.0, 0.0, spec.robot.grasp_offset])
    res = spec.planner.resolution
    d = spec.planner.pregrasp_distance
    rows = []
    P = len(scene.placements)
    total = P * len(spec.planner.grasp_yaws_deg)
    done = 0
    for p in scene.placements:
        point = p.base + np.array([0.0, 0.0, scene.grasp_height])
        prev = None
        for yaw_deg in spec.planner.grasp_yaws_deg:
            done += 1
            progress("grasps", done, total)
            yaw = np.deg2rad(yaw_deg)
            target = grasp_frame(point, yaw)
            seeds = rng.uniform(lo, hi, (spec.planner.ik_seeds, robot.dof))
            seeds[0] = home
            if prev is not None:
                seeds[1] = prev
            sol = solve_ik(robot, target, seeds, tool_offset)
            if len(sol.q) == 0:
                continue
            qs = sol.q[np.all((sol.q >= lo) & (sol.q <= hi), axis=1)]
            qs = qs[checker.configs_free(qs)] if len(qs) else qs
            if len(qs) == 0:
                continue
            # Prefer solutions near home so the roadmap connects grasps through one family of arm poses.
            order = np.argsort(np.linalg.norm(qs - home, axis=1))
            for q in qs[order[:4]]:
                pre_target = target @ translation([0.0, 0.0, -d])
                pre = solve_ik(robot, pre_target, np.vstack([q, q + rng.normal(0, 0.05, (3, robot.dof))]), tool_offset)
                if len(pre.q) == 0:
                    continue
                pq = _best(pre.q, q)
                path = interpolate(pq, q, res)
                if np.max(np.abs(pq - q)) > 0.6 or not checker.configs_free(path).all():
                    continue
                rows.append((p.index, yaw, q, pq))
                prev = q
                break
    if not rows:
        raise SlrsError(f"scene {scene.name!r}: no placement can be grasped; check the shelf pose and the robot base")
    placement = np.array([r[0] for r in rows])
    yaws = np.array([r[1] for r in rows])
    Q = np.stack([r[2] for r in rows])
    PQ = np.stack([r[3] for r in rows])
    pick, place = blocker_tables(scene, checker, placement, Q, PQ, progress)
    return GraspSet(placement, yaws, Q, PQ, pick, place)


def blocker_tables(scene: Scene, checker: CollisionChecker, placement: np.ndarray, Q: np.ndarray,
                   PQ: np.ndarray, progress: ProgressFn = no_progress) -> tuple[np.ndarray, np.ndarray]:
    """(G, P) tables: does an object at placement p collide with the approach of grasp g?"""
    res = scene.planner.resolution
    centres = scene.object_centres()
    held = held_object(scene)
    G, P = len(Q), len(centres)
    pick = np.zeros((G, P), dtype=bool)
    place = np.zeros((G, P), dtype=bool)
    for g in range(G):
        progress("reachability", g + 1, G)
        path = interpolate(PQ[g], Q[g], res)
        for p in range(P):
            if p == placement[g]:
                continue
            obj = centres[p : p + 1]
            pick[g, p] = not checker.configs_free(path, obj, check_self=False, check_static=False).all()
            place[g, p] = pick[g, p] or not checker.configs_free(path, obj, held, check_self=False, check_static=False).all()
    return pick, place
