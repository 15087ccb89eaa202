"""How far any point of a rigid part of the arm can move during a straight joint-space step.

A part (a link's collision body, or an object held in the gripper) hangs off one
FK frame and is enclosed by an oriented box. Along q(t) = q0 + t (q1 - q0), a
point x of the part moves with speed at most sum_j |dq_j| dist(x, axis_j), and
its distance to axis j changes only through the joints after j. Integrating
gives, for a step of joint motion d (|d_j| = |q_j(t) - q_j(t0)|):

    |x(t) - x(t0)| <= sum_j |d_j| r_j(t0)  +  1/2 sum_j |d_j| sum_{m>j} |d_m| reach_m

with r_j(t0) a bound on the distance of the part's box from joint j's axis at the
sample (`axis_distances`) and reach_m a configuration-independent bound on it
(`chain_reach`). The parts are `Parts` (`robot_parts`), the one description of the arm's
rigid parts both users of the bound share: SPITE inflates its swept boxes with it
(slrs.spite.volumes), and the continuous-time checker (slrs.validity.continuous) uses it
and `velocity_bound` to decide how far from a sample a motion is certainly clear.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from slrs.model.robot import Robot


@dataclass
class Parts:
    """Rigid parts of the arm: collision bodies, then (optionally) a held object, each hanging off an FK
    frame with an enclosing oriented box in its own frame, and the configuration-independent reach bound."""

    frame: np.ndarray  # (P,) FK frame index
    offset: np.ndarray  # (P, 4, 4) part frame in its FK frame
    centre: np.ndarray  # (P, 3) enclosing box in the part frame
    rot: np.ndarray  # (P, 3, 3)
    half: np.ndarray  # (P, 3)
    reach: np.ndarray  # (dof, P) chain_reach: distance bound of any point of part p from joint j's axis
    body: np.ndarray  # (P,) the robot body of each part, -1 for the held object
    held: int | None  # index of the held part, None without one

    @property
    def count(self) -> int:
        return len(self.frame)


def robot_parts(robot: Robot, bodies: Sequence[int] | None = None,
                held: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None) -> Parts:
    """The robot's collision bodies `bodies` (default: all, in order), then, if given, a held part on the tool
    link's FK frame: `held` = (part frame in that FK frame (4, 4), box centre (3,), rotation (3, 3) and half
    extents (3,) in the part frame)."""
    idx = list(range(len(robot.bodies))) if bodies is None else [int(k) for k in bodies]
    frame = [robot.bodies[k].frame for k in idx]
    offset = [robot.bodies[k].offset for k in idx]
    centre = [robot.bodies[k].obb_centre for k in idx]
    rot = [robot.bodies[k].obb_rot for k in idx]
    half = [robot.bodies[k].obb_half for k in idx]
    held_index = None
    if held is not None:
        tool = robot.link_index(robot.tool_link)
        held_index = len(frame)
        frame.append(int(robot.link_frame[tool]))
        offset.append(held[0])
        centre.append(np.asarray(held[1], dtype=float))
        rot.append(np.asarray(held[2], dtype=float))
        half.append(np.asarray(held[3], dtype=float))
        idx.append(-1)
    frame_a, offset_a, centre_a, half_a = np.array(frame), np.stack(offset), np.stack(centre), np.stack(half)
    return Parts(frame_a, offset_a, centre_a, np.stack(rot), half_a,
                 chain_reach(robot, frame_a, offset_a, centre_a, half_a), np.array(idx), held_index)


def chain_reach(robot: Robot, frame: np.ndarray, offset: np.ndarray, obb_centre: np.ndarray,
                obb_half: np.ndarray) -> np.ndarray:
    """(dof, P): a bound, valid in every configuration, on the distance of any point of part p from joint j's axis.

    Parts are given by their FK frame (P,), pose in that frame (P, 4, 4) and box centre
    (P, 3) / half extents (P, 3) in the part frame. 0 where joint j does not move part p;
    1 for slides, which move every point by exactly |dq|.
    """
    P, dof = len(frame), robot.dof
    link_len = np.linalg.norm(robot.joint_fixed[:, :3, 3], axis=1)
    # A prismatic joint between joint j and the part lengthens the chain by up to its travel.
    travel = np.where(robot.joint_prismatic, np.maximum(np.abs(robot.lower), np.abs(robot.upper)), 0.0)
    reach = np.zeros((dof, P))
    for p in range(P):
        local = np.linalg.norm(offset[p][:3, :3] @ obb_centre[p] + offset[p][:3, 3]) + np.linalg.norm(obb_half[p])
        for j in range(min(int(frame[p]), dof)):
            if robot.joint_prismatic[j]:
                reach[j, p] = 1.0
                continue
            # Joint j's axis passes through the origin of frame j+1; the part hangs off frame frame[p].
            chain = link_len[j + 1 : frame[p]].sum() + travel[j + 1 : frame[p]].sum()
            reach[j, p] = chain + local
    return reach


def axis_distances(F: np.ndarray, C: np.ndarray, R: np.ndarray, frame: np.ndarray, obb_half: np.ndarray,
                   axes: np.ndarray, prismatic: np.ndarray) -> np.ndarray:
    """(N, dof, P): a bound on the distance of any point of part p's box from joint j's axis at each sample.

    F: FK frames (N, dof+1, 4, 4); C (P, N, 3) and R (P, N, 3, 3): the parts' world boxes;
    frame (P,), obb_half (P, 3). Centre distance plus, per box axis k, h_k times the length
    of that axis' component perpendicular to the joint axis (the triangle inequality over
    the box's three half edges). 0 where joint j does not move part p; 1 for slides.
    """
    N, dof, P = F.shape[0], len(axes), len(frame)
    out = np.zeros((N, dof, P))
    for j in range(dof):
        moved = np.nonzero(frame > j)[0]
        if len(moved) == 0:
            continue
        if prismatic[j]:
            out[:, j, moved] = 1.0
            continue
        o = F[:, j + 1, :3, 3]
        z = F[:, j + 1, :3, :3] @ axes[j]  # (N, 3)
        v = C[moved] - o  # (m, N, 3)
        along = (v * z).sum(axis=2)
        d = np.sqrt(np.maximum((v * v).sum(axis=2) - along**2, 0.0))
        rz = (R[moved] * z[None, :, :, None]).sum(axis=2)  # (m, N, 3): each box axis . z
        perp = np.sqrt(np.maximum(1.0 - rz**2, 0.0))
        out[:, j, moved] = (d + (perp * obb_half[moved][:, None, :]).sum(axis=2)).T
    return out


def step_bound_terms(delta: np.ndarray, r: np.ndarray, reach: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint coefficients (a, b), each (N, dof, P), of the displacement bound for a step s * delta.

    delta: (N, dof) joint motion of the whole segment each sample lies on (signs ignored);
    r: (N, dof, P) from `axis_distances`; reach: (dof, P) from `chain_reach`. While the
    configuration moves by s * delta (s >= 0), every point of part p moves at most
    A s + B s^2 with A = a.sum(1), B = b.sum(1); relative to frame f (a part hanging off
    frame f holds still there) only the joints j >= f count: a[:, f:].sum(1), b[:, f:].sum(1).
    """
    d = np.abs(delta)
    a = d[:, :, None] * r
    # sum over m > j of |d_m| reach[m, p], per sample and joint.
    later = np.cumsum((d[:, ::-1, None] * reach[None, ::-1]), axis=1)[:, ::-1]  # sum over m >= j
    after = np.concatenate([later[:, 1:], np.zeros_like(later[:, :1])], axis=1)
    b = 0.5 * d[:, :, None] * after
    return a, b


def tail_sums(x: np.ndarray) -> np.ndarray:
    """(N, dof+1, P) from per-joint terms (N, dof, P): out[:, f] = sum over joints j >= f (0 at f = dof)."""
    out = np.zeros((x.shape[0], x.shape[1] + 1, x.shape[2]))
    out[:, :-1] = np.cumsum(x[:, ::-1], axis=1)[:, ::-1]
    return out


def certified_step(A: np.ndarray, B: np.ndarray, room: np.ndarray) -> np.ndarray:
    """Largest s >= 0 with A s + B s^2 <= room (0 where room <= 0; inf where nothing moves)."""
    A, B, room = np.broadcast_arrays(np.asarray(A, float), np.asarray(B, float), np.asarray(room, float))
    out = np.zeros(A.shape)
    pos = room > 0
    quad = pos & (B > 0)
    # s = 2 room / (A + sqrt(A^2 + 4 B room)), the stable root of B s^2 + A s - room = 0.
    out[quad] = 2.0 * room[quad] / (A[quad] + np.sqrt(A[quad] ** 2 + 4.0 * B[quad] * room[quad]))
    lin = pos & (B <= 0) & (A > 0)
    out[lin] = room[lin] / A[lin]
    out[pos & (B <= 0) & (A <= 0)] = np.inf
    return out


def velocity_bound(F: np.ndarray, C: np.ndarray, R: np.ndarray, frame: np.ndarray, obb_half: np.ndarray,
                   axes: np.ndarray, prismatic: np.ndarray, delta: np.ndarray,
                   reach: np.ndarray, observers: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A tighter bound from the exact velocity at the sample: coefficients (A, B), each (N, dof+1, P)
    (or (N, observers, P): only the first `observers` frames, e.g. 1 for the world alone).

    Along q(t0) + s * delta a point x of part p moves at most A s + B s^2, seen from FK frame f
    (A[:, f, p], B[:, f, p]; f = 0 is the world): A is the speed at the sample, |v_centre| +
    sum_k h_k |omega x box_axis_k| (joint motions that cancel stay cancelled, unlike
    `axis_distances`), and 2 B bounds the acceleration anywhere on the step,
    sum_{j,m >= f} |delta_j| |delta_m| reach[max(j, m)], since |d2x / dq_j dq_m| is a distance
    from the later joint's axis (or 0 or 1 for slides).
    """
    N, dof, P = F.shape[0], len(axes), len(frame)
    nf = dof + 1 if observers is None else int(observers)
    zs = np.stack([F[:, j + 1, :3, :3] @ axes[j] for j in range(dof)], axis=1)  # (N, dof, 3) world joint axes
    rev = ~np.asarray(prismatic, bool)
    w = zs * (delta * rev)[:, :, None]  # (N, dof, 3) angular velocity each joint contributes
    # A revolute joint j moves point x at w_j x (x - o_j) = w_j x x - w_j x o_j; a slide at z_j delta_j.
    u = np.cross(w, F[:, 1:, :3, 3]) - zs * (delta * ~rev)[:, :, None]
    Wt = np.zeros((N, dof + 1, 3))
    Ut = np.zeros((N, dof + 1, 3))
    Wt[:, :-1] = np.cumsum(w[:, ::-1], axis=1)[:, ::-1]  # sum over joints j >= f
    Ut[:, :-1] = np.cumsum(u[:, ::-1], axis=1)[:, ::-1]
    # Joints f <= j < frame[p] move part p relative to frame f: tail(f) - tail(frame[p]).
    fr = np.minimum(frame, dof)
    f_idx = np.arange(dof + 1)
    live = (f_idx[:nf, None] < fr[None, :]).astype(float)  # (nf, P)
    Om = (Wt[:, :nf, None, :] - Wt[:, None, fr, :]) * live[None, :, :, None]  # (N, nf, P, 3)
    Uo = (Ut[:, :nf, None, :] - Ut[:, None, fr, :]) * live[None, :, :, None]
    Cn = C.transpose(1, 0, 2)  # (N, P, 3)
    V = np.cross(Om, Cn[:, None]) - Uo
    Rn = R.transpose(1, 0, 2, 3)  # (N, P, 3, 3), columns are box axes
    om2 = (Om * Om).sum(-1)
    proj = np.einsum("nfpi,npik->nfpk", Om, Rn)  # Omega . box axis k
    spin = (np.sqrt(np.maximum(om2[..., None] - proj * proj, 0.0)) * obb_half[None, None]).sum(-1)
    A = np.sqrt((V * V).sum(-1)) + spin
    d = np.abs(delta)
    B = np.zeros((N, nf, P))
    for f in range(min(dof, nf)):
        df = d.copy()
        df[:, :f] = 0.0
        before = np.cumsum(df, axis=1) - df  # sum over f <= j < m
        B[:, f] = 0.5 * np.einsum("nm,mp->np", df * df + 2.0 * df * before, reach)
    return A, B
