"""Convex hulls that always exist: a flat, straight or one-point set of vertices gets a thin hull around it.

A URDF's collision mesh may be a single triangle, a flat plate, or (a visual `.dae` used as collision
geometry) hundreds of pieces of which some are single faces; qhull refuses all of those. The hull of
such points thickened by PAD along the directions they do not span still contains every vertex, so it
stays conservative for collision and distance checks.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import QhullError

PAD = 1e-4  # m: how far a degenerate point set is thickened along the directions it does not span
THIN = 1e-7  # m: a point set extending less than this along a direction does not span it


def _padded(points: np.ndarray) -> np.ndarray:
    """The points, and copies moved by +-PAD along every direction they span less than THIN (every
    direction when they span all three: qhull failed on precision, not on dimension)."""
    c = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - c, full_matrices=True)
    proj = (points - c) @ vt.T
    thin = [k for k in range(3) if np.ptp(proj[:, k]) < THIN] or [0, 1, 2]
    out = [points]
    for k in thin:
        out += [points + PAD * vt[k], points - PAD * vt[k]]
    return np.concatenate(out)


def robust_hull(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The convex hull of a mesh's vertices (trimesh's own when qhull can make it), else the hull of the
    vertices thickened by PAD where they are flat: a proper solid containing them either way."""
    try:
        hull = mesh.convex_hull
        if len(hull.faces) >= 4:
            return hull
    except (QhullError, ValueError, IndexError):
        pass
    return points_hull(np.asarray(mesh.vertices, dtype=float))


def points_hull(points: np.ndarray) -> trimesh.Trimesh:
    """A convex solid containing the points (V >= 1, 3): their hull, thickened where they are flat."""
    pts = np.unique(np.asarray(points, dtype=float).reshape(-1, 3), axis=0)
    try:
        hull = trimesh.convex.convex_hull(pts)
        if len(hull.faces) >= 4 and hull.volume > 0:
            return hull
    except (QhullError, ValueError, IndexError):
        pass
    return trimesh.convex.convex_hull(_padded(pts))


def oriented_box(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A tight oriented bounding box of a mesh: centre (3,), rotation (3, 3), half extents (3,) (grown by
    1e-6 m so rounding never leaves a vertex outside); a flat mesh gets a box PAD thick."""
    try:
        to_origin, extents = trimesh.bounds.oriented_bounds(mesh)
    except (QhullError, ValueError, IndexError):
        to_origin, extents = trimesh.bounds.oriented_bounds(robust_hull(mesh))
    T = np.linalg.inv(to_origin)
    half = np.asarray(extents) / 2.0 + 1e-6
    return T[:3, 3].copy(), T[:3, :3].copy(), half
