"""Why a placement has no grasp, in words: the candidate grasps the search tried and what stopped each.

The grasp search (slrs.grasping.grasps) records, for every (placement, shape) it found no grasp
for, what stopped each candidate approach yaw: the object is wider than the gripper opens, IK found
no solution within reach, its solutions lie outside the sampled joint box, the arm or gripper at the
grasp comes within the safety margin of a static obstacle (or of itself), the pre-grasp has no IK
solution or is far from the grasp in joint space, the approach from the pre-grasp is blocked, or the
fingers run into the object. The bodies are named by fcl distances at the configuration (for the
approach: at samples along it, the nearest pair), which names the contact but is not itself the
continuous-time check that refused the grasp.
"""

from __future__ import annotations

from dataclasses import dataclass

import fcl
import numpy as np

from slrs.geometry.fcl_objects import fcl_transform
from slrs.model.scene import Scene
from slrs.validity.collision import CollisionChecker

TOO_WIDE, NO_IK, JOINT_BOX, HITS, PRE_IK, PRE_FAR, APPROACH, FINGERS = (
    "too_wide", "no_ik", "joint_box", "hits", "pregrasp_ik", "pregrasp_far", "approach", "fingers")
APPROACH_SAMPLES = 12  # configurations along a refused approach where the nearest bodies are looked for


@dataclass
class Miss:
    """One candidate grasp that was not kept: where, which approach, why, and the configurations involved."""

    placement: int
    shape: int
    yaw: float  # approach yaw in the world (rad)
    reason: str  # one of the reason codes above
    q: np.ndarray | None = None  # the grasp configuration (HITS, PRE_*, APPROACH, FINGERS)
    pre_q: np.ndarray | None = None  # the pre-grasp (APPROACH)
    width: float = 0.0  # the object's width across the fingers (TOO_WIDE)


def nearest_contact(checker: CollisionChecker, Q: np.ndarray) -> tuple[str, str, float]:
    """(link, body, distance) of the closest robot body to a static obstacle or another robot body over the
    configurations Q (N, dof); body is a static obstacle's name, or "link '<name>'" for the arm itself."""
    robot = checker.robot
    Tb = robot.body_poses(np.atleast_2d(Q))
    best = ("", "", np.inf)
    req = fcl.DistanceRequest()
    for T in Tb:
        for k, body in enumerate(checker.body_objects):
            body.setTransform(fcl_transform(T[k]))
        for k, body in enumerate(checker.body_objects):
            for ob, obj in zip(checker.statics, checker.static_objects):
                d = fcl.distance(body, obj, req, fcl.DistanceResult())
                if d < best[2]:
                    best = (checker.body_names[k], repr(ob.name), float(d))
        for i, j in checker.self_pairs:
            d = fcl.distance(checker.body_objects[i], checker.body_objects[j], req, fcl.DistanceResult())
            if d < best[2]:
                best = (checker.body_names[i], f"link {checker.body_names[j]!r}", float(d))
    return best


def describe(miss: Miss, scene: Scene, checker: CollisionChecker) -> str:
    """One clause saying why a candidate grasp was not kept."""
    opening = scene.spec.robot.finger_opening
    if miss.reason == TOO_WIDE:
        return f"the object is {miss.width * 1000:.0f} mm wide, the gripper opens {opening * 1000:.0f} mm"
    if miss.reason == NO_IK:
        return "no IK solution within reach"
    if miss.reason == JOINT_BOX:
        return "IK solutions only outside the sampled joint box (robot.sample_lower / sample_upper)"
    if miss.reason == HITS and miss.q is not None:
        link, body, d = nearest_contact(checker, miss.q)
        return f"at the grasp, link {link!r} {_meets(d, scene)} {body}"
    if miss.reason == PRE_IK:
        return "the pre-grasp has no IK solution"
    if miss.reason == PRE_FAR:
        return "the pre-grasp is far from the grasp in joint space (more than 0.6 rad)"
    if miss.reason == APPROACH and miss.q is not None and miss.pre_q is not None:
        t = np.linspace(0.0, 1.0, APPROACH_SAMPLES)[:, None]
        link, body, d = nearest_contact(checker, miss.pre_q + t * (miss.q - miss.pre_q))
        return f"the pre-grasp approach is blocked: link {link!r} {_meets(d, scene)} {body}"
    if miss.reason == FINGERS:
        return "the fingers would run into the object itself (it does not fit between them with the margin)"
    return miss.reason


def _meets(d: float, scene: Scene) -> str:
    if d <= 0.0:
        return "hits"
    return f"comes within {d * 1000:.1f} mm (the safety margin is {scene.planner.safety_margin * 1000:.1f} mm) of"


def explain_placement(misses: list[Miss], scene: Scene, checker: CollisionChecker) -> str:
    """Why a (placement, shape) has no grasp: each distinct reason once, with the approach yaws it stopped."""
    by: dict[str, list[float]] = {}
    for m in misses:
        yaw = float(np.rad2deg(m.yaw - scene.placements[m.placement].surface_yaw))
        if scene.planner.grasp_yaws_frame == "world":
            yaw = float(np.rad2deg(m.yaw))
        by.setdefault(describe(m, scene, checker), []).append(yaw)
    if not by:
        return "no side grasp to try (no grasp yaw meets a face of the object)"
    parts = [f"{why} (yaw {', '.join(f'{y:g}' for y in yaws)})" for why, yaws in by.items()]
    return "; ".join(parts)
