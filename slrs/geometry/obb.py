"""Oriented-box kernels: placing link boxes in the world, their bounds, and the separating-axis tests.

Arrays in, arrays out. Oriented boxes are (centre (..., 3), rotation (..., 3, 3), half extents (..., 3)),
or packed as rows of 15 numbers (see pack_obbs) where many are tested at once.
"""

from __future__ import annotations

import numpy as np


def obb_world(T: np.ndarray, centre: np.ndarray, rot: np.ndarray,
              half: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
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


def aabb_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Overlap of AABBs a (N,2,3) with one AABB b (2,3): bool (N,)."""
    return np.all((a[:, 0] <= b[1]) & (a[:, 1] >= b[0]), axis=1)


def pack_obbs(centres: np.ndarray, rots: np.ndarray, halves: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    """Oriented boxes as rows of 15 numbers: centre (3), rotation row-major (9), half extents (3)."""
    n = len(centres)
    return np.concatenate([centres.reshape(n, 3), rots.reshape(n, 9), halves.reshape(n, 3)], axis=1).astype(dtype)


def world_axes_apart(d0, d1, d2, a00, a01, a02, a10, a11, a12, a20, a21, a22, h0, h1, h2, b0, b1, b2):
    """Do the AABB's own 3 face axes separate an oriented box from it?

    d: OBB centre minus AABB centre; a_ik = |R_ik| (R's columns are the OBB's axes in the world);
    h: OBB half extents; b: AABB half extents. Written with arithmetic only, so it runs elementwise
    on numpy arrays (obbs_meet_box) and on scalars inside compiled loops (slrs.spite.kernel): the
    one OBB-vs-AABB kernel, whichever engine drives it. Touching is not apart.
    """
    return ((abs(d0) > b0 + a00 * h0 + a01 * h1 + a02 * h2)
            | (abs(d1) > b1 + a10 * h0 + a11 * h1 + a12 * h2)
            | (abs(d2) > b2 + a20 * h0 + a21 * h1 + a22 * h2))


def face_axes_apart(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, h0, h1, h2, b0, b1, b2):
    """Do the OBB's own 3 face axes a_k separate it from the AABB?

    Same arguments as world_axes_apart but with the signed rotation r: |d . a_k| against
    h_k + sum_i b_i |R_ik|.
    """
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = (abs(r00), abs(r01), abs(r02), abs(r10), abs(r11), abs(r12),
                                                   abs(r20), abs(r21), abs(r22))
    return ((abs(d0 * r00 + d1 * r10 + d2 * r20) > h0 + b0 * a00 + b1 * a10 + b2 * a20)
            | (abs(d0 * r01 + d1 * r11 + d2 * r21) > h1 + b0 * a01 + b1 * a11 + b2 * a21)
            | (abs(d0 * r02 + d1 * r12 + d2 * r22) > h2 + b0 * a02 + b1 * a12 + b2 * a22))


def edge_axes_apart(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, h0, h1, h2, b0, b1, b2, eps):
    """Do the 9 edge-pair axes e_i x a_k separate the OBB from the AABB?

    Arguments as face_axes_apart; eps widens the 9 cross-product tests so a near-degenerate axis
    (edges almost parallel) never separates boxes that meet.
    """
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = (abs(r00), abs(r01), abs(r02), abs(r10), abs(r11), abs(r12),
                                                   abs(r20), abs(r21), abs(r22))
    # e_0 x a_k: |d2 R_1k - d1 R_2k| against b1 |R_2k| + b2 |R_1k| + h_k1 |R_0k2| + h_k2 |R_0k1|.
    apart = ((abs(d2 * r10 - d1 * r20) > b1 * a20 + b2 * a10 + h1 * a02 + h2 * a01 + eps)
             | (abs(d2 * r11 - d1 * r21) > b1 * a21 + b2 * a11 + h2 * a00 + h0 * a02 + eps)
             | (abs(d2 * r12 - d1 * r22) > b1 * a22 + b2 * a12 + h0 * a01 + h1 * a00 + eps))
    # e_1 x a_k: |d0 R_2k - d2 R_0k| against b2 |R_0k| + b0 |R_2k| + h_k1 |R_1k2| + h_k2 |R_1k1|.
    apart = apart | (abs(d0 * r20 - d2 * r00) > b2 * a00 + b0 * a20 + h1 * a12 + h2 * a11 + eps)
    apart = apart | (abs(d0 * r21 - d2 * r01) > b2 * a01 + b0 * a21 + h2 * a10 + h0 * a12 + eps)
    apart = apart | (abs(d0 * r22 - d2 * r02) > b2 * a02 + b0 * a22 + h0 * a11 + h1 * a10 + eps)
    # e_2 x a_k: |d1 R_0k - d0 R_1k| against b0 |R_1k| + b1 |R_0k| + h_k1 |R_2k2| + h_k2 |R_2k1|.
    apart = apart | (abs(d1 * r00 - d0 * r10) > b0 * a10 + b1 * a00 + h1 * a22 + h2 * a21 + eps)
    apart = apart | (abs(d1 * r01 - d0 * r11) > b0 * a11 + b1 * a01 + h2 * a20 + h0 * a22 + eps)
    apart = apart | (abs(d1 * r02 - d0 * r12) > b0 * a12 + b1 * a02 + h0 * a21 + h1 * a20 + eps)
    return apart


def other_axes_apart(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, h0, h1, h2, b0, b1, b2, eps):
    """Do the OBB's 3 face axes or the 9 edge-pair axes separate it from the AABB (face_axes_apart,
    edge_axes_apart)?"""
    r = (r00, r01, r02, r10, r11, r12, r20, r21, r22)
    return face_axes_apart(d0, d1, d2, *r, h0, h1, h2, b0, b1, b2) | edge_axes_apart(d0, d1, d2, *r, h0, h1, h2, b0,
                                                                                      b1, b2, eps)


def obbs_meet_box(obb: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Separating-axis test of packed oriented boxes (N, 15) against axis-aligned boxes: bool (N,).

    box is one box (2, 3) for all, or one per oriented box (N, 2, 3). Exact for boxes (all 15
    candidate axes; agrees with fcl); touching counts as overlap, so the test errs on the
    conservative side. The 3 world axes first (the boxes' own AABB test), then the other 12
    only on the boxes that survive. Used by collision prefiltering, SPITE and the DRM build.
    """
    if len(obb) == 0:
        return np.zeros(0, bool)
    dt = obb.dtype.type
    box = np.asarray(box)
    bc = ((box[..., 0, :] + box[..., 1, :]) / 2.0).astype(dt)
    bh = ((box[..., 1, :] - box[..., 0, :]) / 2.0).astype(dt)
    per_row = box.ndim == 3
    X = obb.T
    d = [X[i] - (bc[:, i] if per_row else bc[i]) for i in range(3)]
    b = [bh[:, i] if per_row else bh[i] for i in range(3)]
    a = [np.abs(X[3 + i]) for i in range(9)]
    ok = ~world_axes_apart(*d, *a, X[12], X[13], X[14], *b)  # type: ignore[call-arg]  # lists of 3, 9, 3
    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        return ok
    X = X[:, idx]
    d = [v[idx] for v in d]
    if per_row:
        b = [v[idx] for v in b]
    ok[idx] = ~other_axes_apart(*d, *X[3:12], X[12], X[13], X[14], *b, dt(1e-6))  # type: ignore[call-arg]
    return ok


def obbs_overlap(ca: np.ndarray, ra: np.ndarray, ha: np.ndarray,
                 cb: np.ndarray, rb: np.ndarray, hb: np.ndarray) -> np.ndarray:
    """Pairwise separating-axis test of oriented boxes a[i] vs b[i] (all 15 axes): bool (N,).

    Touching counts as overlap; near-parallel edge axes get a small tolerance so
    a degenerate cross product never separates boxes that meet.
    """
    Rab = np.einsum("nji,njk->nik", ra, rb)  # b's axes in a's frame
    absR = np.abs(Rab) + 1e-9
    t = np.einsum("nji,nj->ni", ra, cb - ca)  # b's centre in a's frame
    sep = np.any(np.abs(t) > ha + np.einsum("nik,nk->ni", absR, hb), axis=1)
    tb = np.einsum("nik,ni->nk", Rab, t)
    sep |= np.any(np.abs(tb) > hb + np.einsum("nik,ni->nk", absR, ha), axis=1)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for k in range(3):
            k1, k2 = (k + 1) % 3, (k + 2) % 3
            dist = np.abs(t[:, i2] * Rab[:, i1, k] - t[:, i1] * Rab[:, i2, k])
            r_a = ha[:, i1] * absR[:, i2, k] + ha[:, i2] * absR[:, i1, k]
            r_b = hb[:, k1] * absR[:, i, k2] + hb[:, k2] * absR[:, i, k1]
            sep |= dist > r_a + r_b
    return ~sep




# -- compact storage ------------------------------------------------------------------------------
# SPITE keeps millions of boxes; 15 float32 numbers each (60 B) made a 100k-edge roadmap's volumes
# 1.5 GB. Stored instead (15 B): the centre as 3 int16 steps of `centre_unit` from an origin shared
# by a run of boxes, the rotation as a "smallest three" quaternion (3 int16: the largest component is
# dropped and made positive, the other three are stored, and the lowest bits of the first two say which
# was dropped) and the half extents beyond a per-part base as 3 uint8 steps of a per-part `unit`.
# Decoding never shrinks a box: the stored half extents are computed in the *decoded* frame around the
# *decoded* centre so that the decoded box contains the original one, and rounded upwards.

QUAT_SCALE = 16383.0 * 2.0**0.5  # int steps per unit of a stored quaternion component (|component| <= 1/sqrt 2)


def quat_unpack(c0, c1, c2):
    """Quaternion (x, y, z, w) from its three stored int16 values (see encode_obbs), not normalised.

    Arithmetic only (no branches), so it runs on numpy arrays and on scalars in compiled loops alike.
    """
    idx = (c0 & 1) + 2 * (c1 & 1)
    a = (c0 >> 1) / QUAT_SCALE
    b = (c1 >> 1) / QUAT_SCALE
    c = (c2 >> 1) / QUAT_SCALE
    m = (1.0 - a * a - b * b - c * c)
    m = (m + abs(m)) * 0.5  # max(m, 0) without a branch
    m = m**0.5
    return (a + (m - a) * (idx == 0), b + (a - b) * (idx == 0) + (m - b) * (idx == 1),
            b + (m - b) * (idx == 2) + (c - b) * (idx == 3), c + (m - c) * (idx == 3))


def quat_rotation(qx, qy, qz, qw):
    """Rotation matrix entries r00..r22 (row-major) of a quaternion (any non-zero length).

    Arithmetic only, so it runs on numpy arrays and on scalars in compiled loops alike.
    """
    s = 2.0 / (qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx, qy, qz, qw
    return (1.0 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),
            s * (x * y + z * w), 1.0 - s * (x * x + z * z), s * (y * z - x * w),
            s * (x * z - y * w), s * (y * z + x * w), 1.0 - s * (x * x + y * y))


def quat_pack(q: np.ndarray) -> np.ndarray:
    """(N, 3) int16 smallest-three form of unit quaternions q (N, 4) (x, y, z, w); quat_unpack inverts it."""
    q = np.asarray(q, dtype=np.float64)
    idx = np.argmax(np.abs(q), axis=1)
    q = q * np.where(q[np.arange(len(q)), idx] < 0, -1.0, 1.0)[:, None]
    keep = np.ones(q.shape, bool)
    keep[np.arange(len(q)), idx] = False
    rest = q[keep].reshape(-1, 3)
    k = np.clip(np.rint(rest * QUAT_SCALE), -16383, 16383).astype(np.int32) * 2
    k[:, 0] += idx & 1
    k[:, 1] += idx >> 1
    return k.astype(np.int16)


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations of packed quaternions (N, 3) int16."""
    c = [q[:, i].astype(np.int64) for i in range(3)]
    return np.stack(quat_rotation(*quat_unpack(*c)), axis=-1).reshape(-1, 3, 3)


def encode_obbs(centres: np.ndarray, rots: np.ndarray, halves: np.ndarray, base: np.ndarray, unit: float,
                origin: np.ndarray, centre_unit: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Compact (centre offsets int16 (N,3), quaternion int16 (N,3), extra half extents uint8 (N,3)) of boxes
    (centres, rots, halves) whose decoded form (decode_obbs, same base (3,), unit, origin (N,3) float32 and
    centre_unit) contains each original box. ValueError if a value does not fit its integer type."""
    from scipy.spatial.transform import Rotation

    q = quat_pack(Rotation.from_matrix(rots).as_quat())  # (x, y, z, w)
    Rd = _quat_matrix(q)
    off = np.rint((centres - origin.astype(np.float64)) / centre_unit)
    if off.size and np.abs(off).max() > 32767:
        raise ValueError(f"encode_obbs: a centre is {float(np.abs(off).max() * centre_unit):.3f} m from its origin, "
                         f"beyond 32767 steps of {centre_unit:g} m")
    dec = origin.astype(np.float64) + off * centre_unit
    # Half extents along the decoded axes that cover the original box and the centre's displacement.
    Rt = Rd.transpose(0, 2, 1)
    need = (np.matmul(np.abs(np.matmul(Rt, rots)), halves[:, :, None])[:, :, 0]
            + np.abs(np.matmul(Rt, (centres - dec)[:, :, None])[:, :, 0]))
    # One unit more than the ceiling covers float64 rounding in the sum base + k * unit.
    steps = np.ceil(np.maximum(need - base, 0.0) / unit) + 1
    if steps.size and steps.max() > 255:
        raise ValueError(f"encode_obbs: half extents exceed base by {float(np.max(need - base)):.4f} m, "
                         f"more than 255 units of {unit:g} m")
    return off.astype(np.int16), q, steps.astype(np.uint8)


def decode_obbs(origin: np.ndarray, offset: np.ndarray, centre_unit: float, quat: np.ndarray, extra: np.ndarray,
                base: np.ndarray, unit: np.ndarray | float) -> np.ndarray:
    """Packed float64 boxes (N, 15) from the compact form of encode_obbs (base (N,3) or (3,), unit (N,1) or scalar)."""
    r = _quat_matrix(quat).reshape(-1, 9)
    c = origin.astype(np.float64) + offset * centre_unit
    h = base + extra * unit
    return np.concatenate([c, r, h], axis=1)
