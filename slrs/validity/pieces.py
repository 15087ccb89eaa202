"""Convex pieces of a link body: the hulls a continuous-time check measures distances to.

A body's collision mesh is contained in its hull, or, when its connected parts' hulls are much tighter (a
gripper's open fingers), in those; fcl's GJK measures distances to convex pieces ~50x faster than to meshes, and
a distance to a piece never exceeds the distance to the part of the mesh inside it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import fcl
import numpy as np
import trimesh
from scipy.cluster.vq import kmeans2

from slrs.geometry.fcl_objects import collision_object
from slrs.geometry.hulls import oriented_box, robust_hull
from slrs.model.robot import Body, Robot, RobotError

MAX_PIECES = 16  # convex pieces per body at most (parts beyond are grouped): bounds the fcl calls per pair
PIECES_GAIN = 0.8  # split a body into its connected pieces' hulls when they fill less than this share of its hull


@dataclass
class Piece:
    """A convex fcl object containing part of a body, and its oriented box, in the body's frame."""

    obj: fcl.CollisionObject
    centre: np.ndarray  # (3,)
    rot: np.ndarray  # (3, 3)
    half: np.ndarray  # (3,)


def _components(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """A mesh's connected parts, at most MAX_PIECES of them.

    A visual mesh used as collision geometry often repeats each vertex per face group (for its normals and
    texture), so it splits into hundreds of parts; those are joined where they share positions, and if there
    are still too many, grouped by nearness (k-means on their centres, seeded: the same grouping every
    build). Every triangle stays in exactly one returned part.
    """
    comps = mesh.split(only_watertight=False) if len(mesh.faces) else []
    if len(comps) <= MAX_PIECES:
        return list(comps)
    merged = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    merged.merge_vertices(merge_tex=True, merge_norm=True)
    comps = merged.split(only_watertight=False)
    if len(comps) <= MAX_PIECES:
        return list(comps)
    centres = np.stack([c.vertices.mean(axis=0) for c in comps])
    _, label = kmeans2(centres, MAX_PIECES, seed=0, minit="++")
    return [cast(trimesh.Trimesh, trimesh.util.concatenate([comps[i] for i in np.nonzero(label == g)[0]]))
            for g in np.unique(label)]


def convex_pieces(mesh: trimesh.Trimesh) -> tuple[list[Piece], bool]:
    """Convex pieces whose union contains a mesh: its hull, or its connected parts' hulls when those are
    much tighter (a gripper's fingers); and whether they are the mesh exactly (every part convex).

    Distances to the pieces never exceed the mesh's, and fcl measures them with GJK, ~50x faster
    than between meshes; the mesh is consulted only when a piece comes within the margin. A part that
    is flat (a single triangle, a plate) gets a hull thickened by slrs.geometry.hulls.PAD, which still
    contains it, so no triangle is ever left out.
    """
    with np.errstate(divide="ignore", invalid="ignore"):  # trimesh's centre of mass of a flat part
        hulls = [robust_hull(mesh)]
        comps = _components(mesh)
        if len(comps) > 1:
            pieces = [robust_hull(c) for c in comps]
            if sum(h.volume for h in pieces) < PIECES_GAIN * hulls[0].volume:
                hulls = pieces
        vol = abs(float(mesh.volume)) if mesh.is_watertight else 0.0
    exact = vol > 0 and abs(sum(h.volume for h in hulls) - vol) <= 1e-9 * max(vol, 1e-12) + 1e-15
    out = []
    for h in hulls:
        faces = np.hstack([np.full((len(h.faces), 1), 3), h.faces]).astype(np.int32).ravel()
        obj = collision_object(fcl.Convex(np.asarray(h.vertices, dtype=float), len(h.faces), faces))
        centre, rot, half = oriented_box(h)
        out.append(Piece(obj, centre, rot, half))
    return out, bool(exact)


def body_pieces(robot: Robot, body: Body) -> tuple[list[Piece], bool]:
    """A robot body's convex pieces; anything qhull or fcl still cannot take is one line naming link and file."""
    try:
        return convex_pieces(body.mesh)
    except Exception as e:  # noqa: BLE001  # a last resort: the hulls above handle every case known
        raise RobotError(f"{robot.urdf_path}: link {body.link!r}: no convex pieces of its collision mesh "
                         f"({type(e).__name__}: {str(e).splitlines()[0][:120] if str(e) else ''}); give the "
                         f"link a simpler collision mesh (an .stl, or a box)") from None

