"""SPITE's outer approximations: per-part oriented boxes swept along every roadmap edge, and their AABB tree.

Build, once per roadmap: every edge is sampled at the roadmap's resolution and
each collision body of the arm (plus the object it may be holding, as one
more "part": the bounding box of every way the grasps hold an object, so one
set of volumes serves objects of every shape) gets an oriented box at every sample. Each box is inflated by
half a bound on how far any point of that part moves between consecutive
samples, so the boxes of an edge contain the part's whole continuous sweep, not
just the samples. Boxes are grouped into chunks of consecutive samples per
(edge, part); the chunks' axis-aligned bounds go into an AABB tree
(slrs.geometry.bvh). The runtime labeller that queries them is slrs.spite.labels.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from slrs.core import cache
from slrs.core.progress import ProgressFn, no_progress
from slrs.geometry.bvh import AABBTree, build_tree
from slrs.geometry.obb import obbs_overlap, pack_obbs
from slrs.validity.interpolation import edge_steps, interpolate_many

if TYPE_CHECKING:
    from slrs.roadmap.workspace import Workspace

CHUNK = 8  # samples per tree leaf item: smaller = tighter boxes but more items
SUBSTEPS = 2  # volume samples per roadmap-resolution step: more = thinner inflation, more boxes
LEAF_SIZE = 16  # tree items per leaf (measured best for chunked swept volumes)
PAD = 1e-5  # m added to every half extent: covers float32 storage and rounding
BUILD_CONFIGS = 40_000  # configurations per build batch (bounds peak memory)


@dataclass
class Parts:
    """The rigid parts SPITE bounds: arm collision bodies, then the held object (last)."""

    frame: np.ndarray  # (P,) FK frame index
    offset: np.ndarray  # (P, 4, 4) part pose in that frame
    obb_centre: np.ndarray  # (P, 3) in the part frame
    obb_rot: np.ndarray  # (P, 3, 3)
    obb_half: np.ndarray  # (P, 3)
    reach: np.ndarray  # (dof, P): bound on the distance of any point of part p from joint j's axis
    held_ok: np.ndarray  # (P,) parts allowed to touch the held object (the gripper, and itself)

    @property
    def count(self) -> int:
        return len(self.frame)


def held_part(ws: "Workspace") -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The held part in the tool frame: (tool_T_part (4, 4), centre, rotation, half extents) of its box.

    With one way of holding (one object shape), the held shape's own bounding box; with
    several, the tool-aligned box around all of their bounding boxes, so it contains any
    object the arm may carry.
    """
    kinds = ws.held_kinds()
    if len(kinds) == 1:
        c, R, h = kinds[0].shape.local_box()
        return kinds[0].tool_T_object, c, R, h
    corners = np.vstack([k.shape.corners(k.tool_T_object) for k in kinds])  # in the tool frame
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    return np.eye(4), (lo + hi) / 2.0, np.eye(3), (hi - lo) / 2.0


def robot_parts(ws: "Workspace") -> Parts:
    """Arm bodies plus the held object, with configuration-independent reach bounds per joint."""
    robot = ws.robot
    bodies = _uncovered(robot.bodies, ws.checker.held_excluded)
    frames = [robot.bodies[k].frame for k in bodies]
    offsets = [robot.bodies[k].offset for k in bodies]
    centres = [robot.bodies[k].obb_centre for k in bodies]
    rots = [robot.bodies[k].obb_rot for k in bodies]
    halves = [robot.bodies[k].obb_half for k in bodies]
    tool = robot.link_index(robot.tool_link)
    tool_T_part, c, R, h = held_part(ws)
    frames.append(int(robot.link_frame[tool]))
    offsets.append(robot.link_offset[tool] @ tool_T_part)
    centres.append(np.asarray(c, dtype=float))
    rots.append(np.asarray(R, dtype=float))
    halves.append(np.asarray(h, dtype=float))
    P, dof = len(frames), robot.dof
    link_len = np.linalg.norm(robot.joint_fixed[:, :3, 3], axis=1)
    # A prismatic joint between joint j and the part lengthens the chain by up to its travel.
    travel = np.where(robot.joint_prismatic, np.maximum(np.abs(robot.lower), np.abs(robot.upper)), 0.0)
    reach = np.zeros((dof, P))
    for p in range(P):
        local = np.linalg.norm(offsets[p][:3, :3] @ centres[p] + offsets[p][:3, 3]) + np.linalg.norm(halves[p])
        for j in range(min(frames[p], dof)):
            if robot.joint_prismatic[j]:
                reach[j, p] = 1.0  # a slide moves every point by exactly |dq|
                continue
            # Joint j's axis passes through the origin of frame j+1; the part hangs off frame frames[p].
            chain = link_len[j + 1 : frames[p]].sum() + travel[j + 1 : frames[p]].sum()
            reach[j, p] = chain + local
    held_ok = np.append(ws.checker.held_excluded[bodies], True)
    return Parts(np.array(frames), np.stack(offsets), np.stack(centres), np.stack(rots), np.stack(halves),
                 reach, held_ok)


_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def _box_inside(inner, outer) -> bool:
    """Is body `inner`'s box inside body `outer`'s box (both in the frame they hang off)?"""
    def placed(b):
        return b.offset[:3, :3] @ b.obb_centre + b.offset[:3, 3], b.offset[:3, :3] @ b.obb_rot

    ci, Ri = placed(inner)
    co, Ro = placed(outer)
    corners = ci + (_CORNERS * inner.obb_half) @ Ri.T
    return bool(np.all(np.abs((corners - co) @ Ro) <= outer.obb_half))


def _uncovered(bodies: list, held_excluded: np.ndarray) -> list[int]:
    """Bodies whose box is not inside the box of another body on the same frame.

    A covered body needs no volumes of its own: the covering box, with its own (larger)
    inflation, contains everything the covered one sweeps. The cover must be at least as
    strict about touching a held object; of two identical boxes the first is kept.
    """
    keep = []
    for k, b in enumerate(bodies):
        covered = any(
            m != k and o.frame == b.frame and not (held_excluded[m] and not held_excluded[k])
            and _box_inside(b, o) and (m < k or not _box_inside(o, b))
            for m, o in enumerate(bodies))
        if not covered:
            keep.append(k)
    return keep


def part_obbs(F: np.ndarray, parts: Parts) -> tuple[np.ndarray, np.ndarray]:
    """World OBB centres (P, N, 3) and rotations (P, N, 3, 3) of every part at FK frames F (N, dof+1, 4, 4)."""
    P, N = parts.count, F.shape[0]
    C = np.empty((P, N, 3))
    R = np.empty((P, N, 3, 3))
    for p in range(P):
        Fp = F[:, parts.frame[p]]
        T_R = Fp[:, :3, :3] @ parts.offset[p][:3, :3]
        T_t = Fp[:, :3, :3] @ parts.offset[p][:3, 3] + Fp[:, :3, 3]
        C[p] = T_R @ parts.obb_centre[p] + T_t
        R[p] = T_R @ parts.obb_rot[p]
    return C, R


def axis_distances(F: np.ndarray, C: np.ndarray, R: np.ndarray, parts: Parts, axes: np.ndarray,
                   prismatic: np.ndarray) -> np.ndarray:
    """(N, dof, P): a bound on the distance of any point of part p's box from joint j's axis.

    Centre distance plus, per box axis k, h_k times the length of that axis' component
    perpendicular to the joint axis (the triangle inequality over the box's three half
    edges). 0 where joint j does not move part p; 1 for slides, which move every point by |dq|.
    """
    N, dof, P = F.shape[0], len(axes), parts.count
    out = np.zeros((N, dof, P))
    for j in range(dof):
        moved = np.nonzero(parts.frame > j)[0]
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
        out[:, j, moved] = (d + (perp * parts.obb_half[moved][:, None, :]).sum(axis=2)).T
    return out


@dataclass
class Volumes:
    """The outer approximations of one roadmap, as flat arrays.

    Sample s (edges' intermediates first, then one per node) and part p have
    their box at row p * S + s. A chunk is a run of samples of one element;
    tree item p * K + k is chunk k of part p.
    """

    obb: np.ndarray  # (P*S, 15) float32 packed boxes (see pack_obbs), inflated and padded
    chunk_start: np.ndarray  # (K,) first sample of each chunk
    chunk_stop: np.ndarray  # (K,)
    chunk_elem: np.ndarray  # (K,) element: edge e, or E + node n
    held_static: np.ndarray  # (E+N,) bool: the held part's boxes meet the shelf or the arm
    tree: AABBTree
    samples: int  # S
    parts: int  # P
    tree_s: float = 0.0  # time spent building the tree (the rest of a build is the boxes)

    def arrays(self) -> dict[str, np.ndarray]:
        d = {k: getattr(self, k) for k in ("obb", "chunk_start", "chunk_stop", "chunk_elem", "held_static")}
        d["shape"] = np.array([self.samples, self.parts])
        d["tree_s"] = np.array(self.tree_s)
        d.update(self.tree.arrays("tree_"))
        return d

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> "Volumes":
        S, P = (int(x) for x in d["shape"])
        return cls(d["obb"], d["chunk_start"], d["chunk_stop"], d["chunk_elem"],
                   d["held_static"], AABBTree.from_arrays(d, "tree_"), S, P, float(d["tree_s"]))


def build_volumes(ws: "Workspace", chunk: int = CHUNK, progress: ProgressFn = no_progress,
                  substeps: int = SUBSTEPS) -> Volumes:
    """Inflated per-sample part boxes for every edge and node, their chunks, and the AABB tree over chunks."""
    rm, robot = ws.roadmap, ws.robot
    parts = robot_parts(ws)
    P = parts.count
    E, N = len(rm.edges), len(rm.nodes)
    Qa, Qb = rm.nodes[rm.edges[:, 0]], rm.nodes[rm.edges[:, 1]]
    steps = edge_steps(Qa, Qb, rm.resolution / substeps) if E else np.zeros(0, int)
    counts = np.concatenate([steps + 1, np.ones(N, int)])  # samples per element
    S = int(counts.sum())
    elem_first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    # Per-step joint motion of every element (zero for nodes) and the second-order term of the
    # inflation: how far joints after j can move a part relative to joint j's axis within one step.
    dq = np.zeros((E + N, robot.dof))
    if E:
        dq[:E] = np.abs(Qb - Qa) / steps[:, None]
    later = np.cumsum((dq[:, :, None] * parts.reach[None])[:, ::-1], axis=1)[:, ::-1]  # (E+N, dof, P) sum m>=j
    drift = np.concatenate([later[:, 1:], np.zeros_like(later[:, :1])], axis=1)  # sum over m > j
    obb = np.empty((P * S, 15), np.float32)
    box_lo = np.empty((P * S, 3))
    box_hi = np.empty((P * S, 3))
    held_static = np.zeros(E + N, bool)
    statics = [b.obb() for b in ws.scene.statics]  # bounding boxes of the shelf's boxes and the other obstacles
    shelf_c = np.stack([b[0] for b in statics]) if statics else np.zeros((0, 3))
    shelf_r = np.stack([b[1] for b in statics]) if statics else np.zeros((0, 3, 3))
    shelf_h = np.stack([b[2] for b in statics]) if statics else np.zeros((0, 3))
    # Batches of whole elements, about BUILD_CONFIGS samples each.
    cuts = np.searchsorted(np.cumsum(counts), np.arange(BUILD_CONFIGS, S + BUILD_CONFIGS, BUILD_CONFIGS)) + 1
    bounds = np.unique(np.clip(np.concatenate([[0], cuts, [E + N]]), 0, E + N))
    for lo_e, hi_e in zip(bounds[:-1], bounds[1:]):
        el = np.arange(lo_e, hi_e)
        Q, owner = _element_samples(rm.nodes, rm.edges, rm.resolution / substeps, el)
        s0 = int(elem_first[lo_e])
        rows = slice(s0, s0 + len(Q))
        F = robot.frames(Q)
        C, R = part_obbs(F, parts)
        r = axis_distances(F, C, R, parts, robot.joint_axes, robot.joint_prismatic)  # (n, dof, P)
        grow = 0.5 * (dq[owner][:, :, None] * (r + drift[owner])).sum(axis=1) + PAD
        H = parts.obb_half[:, None, :] + grow.T[:, :, None]  # (P, n, 3)
        ext = (np.abs(R) * H[:, :, None, :]).sum(axis=3)
        for p in range(P):
            at = slice(p * S + rows.start, p * S + rows.stop)
            obb[at] = pack_obbs(C[p], R[p], H[p])
            box_lo[at], box_hi[at] = C[p] - ext[p], C[p] + ext[p]
        rel = _relative_growth(dq[owner], r, drift[owner], parts)
        held_static[el] = _held_meets_static(C, R, H, rel, parts, (shelf_c, shelf_r, shelf_h), owner - lo_e, len(el))
        progress("spite: swept volumes", int(hi_e), E + N)
    # Chunks: runs of `chunk` samples within one element.
    nchunk = -(-counts // chunk)
    chunk_elem = np.repeat(np.arange(E + N), nchunk)
    within = np.arange(len(chunk_elem)) - np.repeat(np.cumsum(nchunk) - nchunk, nchunk)
    chunk_start = elem_first[chunk_elem] + within * chunk
    chunk_stop = np.minimum(chunk_start + chunk, elem_first[chunk_elem] + counts[chunk_elem])
    K = len(chunk_elem)
    ilo = np.empty((P * K, 3))
    ihi = np.empty((P * K, 3))
    for p in range(P):
        ilo[p * K:(p + 1) * K] = np.minimum.reduceat(box_lo[p * S:(p + 1) * S], chunk_start, axis=0)
        ihi[p * K:(p + 1) * K] = np.maximum.reduceat(box_hi[p * S:(p + 1) * S], chunk_start, axis=0)
    progress("spite: AABB tree", 0, 1)
    t0 = time.perf_counter()
    tree = build_tree(ilo, ihi, leaf_size=LEAF_SIZE)
    progress("spite: AABB tree", 1, 1)
    return Volumes(obb, chunk_start, chunk_stop, chunk_elem, held_static, tree, S, P, time.perf_counter() - t0)


def _element_samples(nodes: np.ndarray, edges: np.ndarray, resolution: float, el: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the consecutive elements `el` (edges 0..E-1, then nodes) in order, with the owning element of each."""
    E = len(edges)
    e, v = el[el < E], el[el >= E]
    Qe, oe = interpolate_many(nodes[edges[e, 0]], nodes[edges[e, 1]], resolution)
    return np.vstack([Qe, nodes[v - E]]), np.concatenate([e[oe], v])


def _relative_growth(dq: np.ndarray, r: np.ndarray, drift: np.ndarray, parts: Parts) -> np.ndarray:
    """(P, n): inflation of the held box for testing it against part p in p's own frame.

    Relative to part p only the joints after p's frame move the held object, so
    this is much smaller than the held box's inflation in the world.
    """
    h = parts.count - 1
    out = np.zeros((parts.count, len(dq)))
    for p in range(parts.count - 1):
        js = slice(parts.frame[p], None)
        out[p] = 0.5 * np.einsum("nj,nj->n", dq[:, js], r[:, js, h] + drift[:, js, h]) + PAD
    return out


def _held_meets_static(C: np.ndarray, R: np.ndarray, H: np.ndarray, rel: np.ndarray, parts: Parts,
                       shelf: tuple[np.ndarray, np.ndarray, np.ndarray], local_owner: np.ndarray,
                       n_el: int) -> np.ndarray:
    """Per element of a batch: may the held object meet a static obstacle or a non-gripper arm part?

    Statics (the shelf and the other obstacles, by their bounding boxes): the held boxes inflated
    for world motion (they contain the continuous sweep).
    Arm part p: in p's frame p is still and the held object sweeps within its box
    inflated by `rel[p]`, so that box against p's plain box decides.
    """
    h = parts.count - 1
    n = C.shape[1]
    hit = np.zeros(n, bool)
    for c, r, hf in zip(*shelf):
        hit |= obbs_overlap(C[h], R[h], H[h], np.broadcast_to(c, (n, 3)), np.broadcast_to(r, (n, 3, 3)),
                            np.broadcast_to(hf, (n, 3)))
    for p in np.nonzero(~parts.held_ok)[0]:
        hit |= obbs_overlap(C[h], R[h], parts.obb_half[h] + rel[p][:, None], C[p], R[p],
                            np.broadcast_to(parts.obb_half[p] + PAD, (n, 3)))
    out = np.zeros(n_el, bool)
    out[np.unique(local_owner[hit])] = True
    return out


def source_digest() -> str:
    """Hash of the code that builds the volumes and the tree: part of every cache key made from them."""
    return cache.source_digest("slrs.spite.volumes", "slrs.geometry.obb", "slrs.geometry.bvh")


