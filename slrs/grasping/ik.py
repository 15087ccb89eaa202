"""Damped least-squares inverse kinematics, batched over many seeds at once.

All seeds iterate together as one (S, dof) array, so a few dozen restarts cost
about as much as one. Solutions are verified by forward kinematics.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slrs.geometry.transforms import rotation_error
from slrs.model.robot import Robot


@dataclass(frozen=True)
class IKResult:
    """Converged joint solutions (K, dof) with their position and rotation errors."""

    q: np.ndarray
    pos_err: np.ndarray
    rot_err: np.ndarray


def solve_ik(robot: Robot, target: np.ndarray, seeds: np.ndarray, tool_offset: np.ndarray | None = None,
             iters: int = 150, damping: float = 1e-2, pos_tol: float = 1e-4, rot_tol: float = 1e-3,
             max_step: float = 0.3) -> IKResult:
    """Solve for the tool frame (times `tool_offset`) reaching `target` (4,4) from every seed.

    Returns only the seeds that converged within the joint limits.
    """
    q = np.array(seeds, dtype=float, copy=True)
    lam2 = damping**2
    eye = np.eye(6)
    for _ in range(iters):
        J, T = robot.jacobian(q, tool_offset)
        e = np.concatenate([target[:3, 3] - T[:, :3, 3], rotation_error(T[:, :3, :3], target[:3, :3])], axis=1)
        if np.all((np.linalg.norm(e[:, :3], axis=1) < pos_tol) & (np.linalg.norm(e[:, 3:], axis=1) < rot_tol)):
            break
        JJt = J @ np.swapaxes(J, 1, 2) + lam2 * eye
        dq = np.einsum("nji,nj->ni", J, np.linalg.solve(JJt, e[..., None])[..., 0])
        norm = np.max(np.abs(dq), axis=1, keepdims=True)
        dq *= np.minimum(1.0, max_step / np.maximum(norm, 1e-12))
        q = q + dq
        # Wrap revolute joints into their limits where a full turn makes that possible.
        q = np.where(robot.joint_prismatic, q, _wrap_into(q, robot.lower, robot.upper))
    T = robot.tool_pose(q)
    if tool_offset is not None:
        T = T @ tool_offset
    pe = np.linalg.norm(target[:3, 3] - T[:, :3, 3], axis=1)
    re = np.linalg.norm(rotation_error(T[:, :3, :3], target[:3, :3]), axis=1)
    ok = (pe < pos_tol) & (re < rot_tol) & robot.within_limits(q)
    return IKResult(q[ok], pe[ok], re[ok])


def _wrap_into(q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    two_pi = 2 * np.pi
    up = q > hi
    q = np.where(up & (q - two_pi >= lo), q - two_pi, q)
    down = q < lo
    return np.where(down & (q + two_pi <= hi), q + two_pi, q)
