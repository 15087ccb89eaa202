"""Rigid transforms and box geometry: the bottom layer every other module builds on.

Arrays in, arrays out. Homogeneous transforms are (..., 4, 4) float64 arrays.
Oriented boxes are stored as (centre (…,3), rotation (…,3,3), half extents (…,3)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """Rotation matrix for URDF roll-pitch-yaw angles (fixed axes x, then y, then z)."""
    r, p, y = np.asarray(rpy, dtype=float)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def transform(xyz: np.ndarray | None = None, rpy: np.ndarray | None = None) -> np.ndarray:
    """A 4x4 transform from a translation and URDF roll-pitch-yaw angles."""
    T = np.eye(4)
    if rpy is not None:
        T[:3, :3] = rpy_matrix(rpy)
    if xyz is not None:
        T[:3, 3] = xyz
    return T


def translation(xyz: np.ndarray) -> np.ndarray:
    """A 4x4 pure translation."""
    return transform(xyz=xyz)


def axis_angle_matrices(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Batched Rodrigues rotation: a unit axis (3,) and angles (N,) -> (N, 3, 3)."""
    axis = np.asarray(axis, dtype=float)
    angles = np.asarray(angles, dtype=float)
    K = np.array(
        [[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]]
    )
    s = np.sin(angles)[:, None, None]
    c = np.cos(angles)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def invert(T: np.ndarray) -> np.ndarray:
    """Inverse of (..., 4, 4) rigid transforms."""
    R = T[..., :3, :3]
    t = T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def matrix_to_wxyz(R: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z) of a 3x3 rotation matrix (for viewers)."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = np.sqrt(tr + 1.0) * 2
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = [(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s]
    elif R[1, 1] > R[2, 2]:
        s = np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = [(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s]
    else:
        s = np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = [(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s]
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def rotation_error(R_current: np.ndarray, R_target: np.ndarray) -> np.ndarray:
    """Axis-angle vector (…,3) rotating R_current onto R_target, expressed in the world frame."""
    Re = R_target @ np.swapaxes(R_current, -1, -2)
    v = np.stack([Re[..., 2, 1] - Re[..., 1, 2], Re[..., 0, 2] - Re[..., 2, 0], Re[..., 1, 0] - Re[..., 0, 1]], -1)
    cos = np.clip((np.trace(Re, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    sin = np.sin(angle)
    scale = np.where(sin > 1e-9, angle / (2.0 * np.maximum(sin, 1e-12)), 0.5)
    return v * scale[..., None]


@dataclass(frozen=True)
class Box:
    """An oriented box: a pose (4x4, box centre) and full side lengths."""

    name: str
    size: np.ndarray
    pose: np.ndarray

    @property
    def half(self) -> np.ndarray:
        return np.asarray(self.size, dtype=float) / 2.0

    def aabb(self) -> np.ndarray:
        """Axis-aligned bounds (2, 3): [min, max]."""
        ext = np.abs(self.pose[:3, :3]) @ self.half
        c = self.pose[:3, 3]
        return np.stack([c - ext, c + ext])


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder (axis along world z), centred at `centre`."""

    radius: float
    height: float

    def aabb_at(self, centre: np.ndarray) -> np.ndarray:
        half = np.array([self.radius, self.radius, self.height / 2.0])
        c = np.asarray(centre, dtype=float)
        return np.stack([c - half, c + half])


def obb_world(T: np.ndarray, centre: np.ndarray, rot: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place a box given in a link frame into the world.

    T: (N, 4, 4) link poses; centre (3,), rot (3,3), half (3,) in the link frame.
    Returns centres (N,3), rotations (N,3,3) and the half extents broadcast to (N,3).
    """
    R = T[:, :3, :3]
    c = np.einsum("nij,j->ni", R, centre) + T[:, :3, 3]
    return c, R @ rot, np.broadcast_to(half, c.shape).copy()


def obb_aabb(centres: np.ndarray, rots: np.ndarray, halves: np.ndarray) -> np.ndarray:
    """Axis-aligned bounds of oriented boxes: (N, 2, 3)."""
    ext = np.einsum("nij,nj->ni", np.abs(rots), halves)
    return np.stack([centres - ext, centres + ext], axis=1)


def obb_overlaps_aabb(centres: np.ndarray, rots: np.ndarray, halves: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Separating-axis test of N oriented boxes against one axis-aligned box (2,3).

    Exact for boxes (all 15 candidate axes); touching counts as overlap, so the
    test errs on the conservative side. Returns a bool array (N,).
    """
    b_c = (box[0] + box[1]) / 2.0
    b_h = (box[1] - box[0]) / 2.0
    d = centres - b_c  # (N,3)
    A = rots  # columns are the OBB axes in the world
    absA = np.abs(A)
    # World axes (the AABB's faces).
    sep = np.any(np.abs(d) > b_h + np.einsum("nij,nj->ni", absA, halves), axis=1)
    # OBB face axes: project onto A[:, :, k].
    dA = np.einsum("ni,nik->nk", d, A)
    rb = np.einsum("i,nik->nk", b_h, absA)
    sep |= np.any(np.abs(dA) > halves + rb, axis=1)
    # Cross products e_i x a_k.
    eps = 1e-9
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for k in range(3):
            k1, k2 = (k + 1) % 3, (k + 2) % 3
            # axis L = e_i x a_k ; |d.L| vs projections.
            dist = np.abs(d[:, i2] * A[:, i1, k] - d[:, i1] * A[:, i2, k])
            ra = b_h[i1] * absA[:, i2, k] + b_h[i2] * absA[:, i1, k]
            rb_ = halves[:, k1] * absA[:, i, k2] + halves[:, k2] * absA[:, i, k1]
            sep |= dist > ra + rb_ + eps
    return ~sep


def aabb_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Overlap of AABBs a (N,2,3) with one AABB b (2,3): bool (N,)."""
    return np.all((a[:, 0] <= b[1]) & (a[:, 1] >= b[0]), axis=1)
