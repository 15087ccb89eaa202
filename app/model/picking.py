"""Picking line segments with the pointer's ray: viser 1.1.1 does not report clicks on line segments, so the
workbench takes the scene-wide click's ray and finds the drawn segment it passes closest to (no viser here)."""

from __future__ import annotations

import numpy as np

PICK_ANGLE = 0.012  # rad: how far off the ray (seen from its origin) a segment may be and still be picked


def ray_segment_distances(origin: np.ndarray, direction: np.ndarray, segments: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
    """Closest distance between the ray and each segment (M, 2, 3), and how far along the ray that is (M,).

    Closest points of two lines, clamped to the segment and to the ray's forward half."""
    o = np.asarray(origin, dtype=float)
    d = np.asarray(direction, dtype=float)
    d = d / np.linalg.norm(d)
    a, b = segments[:, 0].astype(float), segments[:, 1].astype(float)
    u = b - a
    w = a - o
    uu = np.einsum("ij,ij->i", u, u)
    ud = u @ d
    wd = w @ d
    wu = np.einsum("ij,ij->i", w, u)
    den = uu - ud ** 2  # |u|^2 |d|^2 - (u.d)^2 with |d| = 1
    s = np.where(den > 1e-12, (ud * wd - wu) / np.where(den > 1e-12, den, 1.0), 0.0)
    s = np.clip(s, 0.0, 1.0)
    p = a + u * s[:, None]
    t = np.maximum((p - o) @ d, 0.0)
    # Re-project the ray's point onto the segment once more (the clamp may have moved it).
    q = o + np.outer(t, d)
    s2 = np.clip(np.einsum("ij,ij->i", q - a, u) / np.where(uu > 0, uu, 1.0), 0.0, 1.0)
    p = a + u * s2[:, None]
    t = np.maximum((p - o) @ d, 0.0)
    dist = np.linalg.norm(p - (o + np.outer(t, d)), axis=1)
    return dist, t


def pick_segment(origin: np.ndarray, direction: np.ndarray, segments: np.ndarray,
                 max_angle: float = PICK_ANGLE) -> int | None:
    """Index of the segment the ray picks: the nearest to the camera among those within `max_angle` of the ray
    (as seen from its origin); None if none is that close."""
    if len(segments) == 0:
        return None
    dist, t = ray_segment_distances(origin, direction, segments)
    ok = (t > 1e-6) & (dist <= max_angle * t)
    if not ok.any():
        return None
    idx = np.flatnonzero(ok)
    # Among the close ones, the one the ray passes closest to in angle, then the nearer one.
    return int(idx[np.lexsort((t[idx], dist[idx] / t[idx]))[0]])
