"""Oriented-box kernels: placing link boxes in the world, their bounds, and the separating-axis tests.

Arrays in, arrays out. Oriented boxes are (centre (..., 3), rotation (..., 3, 3), half extents (..., 3)),
or packed as rows of 15 numbers (see pack_obbs) where many are tested at once.
"""

from __future__ import annotations

import numpy as np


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


def pack_obbs(centres: np.ndarray, rots: np.ndarray, halves: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    """Oriented boxes as rows of 15 numbers: centre (3), rotation row-major (9), half extents (3)."""
    n = len(centres)
    return np.concatenate([centres.reshape(n, 3), rots.reshape(n, 9), halves.reshape(n, 3)], axis=1).astype(dtype)


def obbs_meet_box(obb: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Separating-axis test of packed oriented boxes (N, 15) against one axis-aligned box (2, 3): bool (N,).

    The 15 axes of obb_overlaps_aabb, evaluated column by column on
    1-D arrays: the 3 world axes first (the boxes' own AABB test), then the other
    12 only on the boxes that survive. Touching counts as overlap.
    """
    if len(obb) == 0:
        return np.zeros(0, bool)
    dt = obb.dtype.type
    bc = ((box[0] + box[1]) / 2.0).astype(dt)
    bh = ((box[1] - box[0]) / 2.0).astype(dt)
    X = obb.T
    d = [X[i] - bc[i] for i in range(3)]
    a = [[np.abs(X[3 + 3 * i + k]) for k in range(3)] for i in range(3)]
    h = [X[12 + k] for k in range(3)]
    ok = np.ones(len(obb), bool)
    for i in range(3):
        ok &= np.abs(d[i]) <= bh[i] + a[i][0] * h[0] + a[i][1] * h[1] + a[i][2] * h[2]
    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        return ok
    X = X[:, idx]
    d = [v[idx] for v in d]
    r = [[X[3 + 3 * i + k] for k in range(3)] for i in range(3)]
    a = [[np.abs(r[i][k]) for k in range(3)] for i in range(3)]
    h = [X[12 + k] for k in range(3)]
    keep = np.ones(len(idx), bool)
    for k in range(3):
        proj = d[0] * r[0][k] + d[1] * r[1][k] + d[2] * r[2][k]
        keep &= np.abs(proj) <= h[k] + bh[0] * a[0][k] + bh[1] * a[1][k] + bh[2] * a[2][k]
    eps = dt(1e-6)
    for i in range(3):
        i1, i2 = (i + 1) % 3, (i + 2) % 3
        for k in range(3):
            k1, k2 = (k + 1) % 3, (k + 2) % 3
            dist = np.abs(d[i2] * r[i1][k] - d[i1] * r[i2][k])
            keep &= dist <= bh[i1] * a[i2][k] + bh[i2] * a[i1][k] + h[k1] * a[i][k2] + h[k2] * a[i][k1] + eps
    ok[idx] = keep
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


