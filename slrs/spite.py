"""SPITE dynamic roadmap (Ashur et al., WAFR 2024): live validity labels for every roadmap edge and node.

Build, once per roadmap: every edge is sampled at the roadmap's resolution and
each collision body of the arm (plus the cylinder it may be holding, as one
more "part") gets an oriented box at every sample. Each box is inflated by
half a bound on how far any point of that part moves between consecutive
samples, so the boxes of an edge contain the part's whole continuous sweep, not
just the samples. Boxes are grouped into chunks of consecutive samples per
(edge, part); the chunks' axis-aligned bounds go into an AABB tree (slrs.bvh).

Update, per object move: the tree gives the chunks whose bounds meet the
object's box, an exact vectorised separating-axis test of their oriented boxes
against that box decides which elements the object blocks, and per-object
blocker lists plus per-element counters make moving an object away restore
what it blocked. Labels:

- VALID: no object meets the element's outer approximation (guaranteed free of objects);
- UNKNOWN: some object meets it (may or may not collide);
- INVALID: an exact fcl check found a collision; cleared when an object that
  blocked it at the time moves or is removed.

With `held=True` the labels are for carrying the held cylinder: the held part's
boxes count too, and edges whose held boxes meet the shelf or the arm itself
(precomputed once) are UNKNOWN until exact-checked, because the roadmap was
validated without a held object.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from slrs import cache
from slrs.bvh import AABBTree, build_tree, expand_ranges
from slrs.collision import edge_steps, interpolate_many
from slrs.errors import SlrsError
from slrs.progress import ProgressFn, no_progress

if TYPE_CHECKING:
    from slrs.workspace import Workspace

VALID, UNKNOWN, INVALID = 0, 1, 2

CHUNK = 8  # samples per tree leaf item: smaller = tighter boxes but more items
SUBSTEPS = 2  # volume samples per roadmap-resolution step: more = thinner inflation, more boxes
LEAF_SIZE = 16  # tree items per leaf (measured best for chunked swept volumes)
UNKNOWN_PENALTY = 4.0  # best_path cost of an unknown edge: length * (1 + penalty)
WORKSPACE_MARGIN = 1.0  # m beyond the swept volumes' bounds where an object centre is still accepted
PAD = 1e-5  # m added to every half extent: covers float32 storage and rounding
BUILD_CONFIGS = 40_000  # configurations per build batch (bounds peak memory)


class SpiteError(SlrsError):
    """Bad input to the dynamic roadmap (unknown or duplicate object, bad centre, bad node)."""


@dataclass
class PathEstimate:
    """A roadmap path and how much of it is known to be free."""

    nodes: list[int]
    edges: list[int]
    likelihood: float  # valid edges / edges on the path (1.0 for a zero-edge path)
    labels: np.ndarray  # label of each edge on the path


@dataclass
class ValidatedPath:
    """The result of semi-lazy validation."""

    nodes: list[int] | None  # a fully validated path, or None if none exists
    exact_checks: int  # edges exact-checked with fcl during this call
    searches: int  # roadmap searches run


@dataclass
class Parts:
    """The rigid parts SPITE bounds: arm collision bodies, then the held cylinder (last)."""

    frame: np.ndarray  # (P,) FK frame index
    offset: np.ndarray  # (P, 4, 4) part pose in that frame
    obb_centre: np.ndarray  # (P, 3) in the part frame
    obb_rot: np.ndarray  # (P, 3, 3)
    obb_half: np.ndarray  # (P, 3)
    reach: np.ndarray  # (dof, P): bound on the distance of any point of part p from joint j's axis
    held_ok: np.ndarray  # (P,) parts allowed to touch the held cylinder (the gripper, and itself)

    @property
    def count(self) -> int:
        return len(self.frame)


def robot_parts(ws: "Workspace") -> Parts:
    """Arm bodies plus the held cylinder, with configuration-independent reach bounds per joint."""
    robot = ws.robot
    bodies = _uncovered(robot.bodies, ws.checker.held_excluded)
    frames = [robot.bodies[k].frame for k in bodies]
    offsets = [robot.bodies[k].offset for k in bodies]
    centres = [robot.bodies[k].obb_centre for k in bodies]
    rots = [robot.bodies[k].obb_rot for k in bodies]
    halves = [robot.bodies[k].obb_half for k in bodies]
    tool = robot.link_index(robot.tool_link)
    cyl = ws.held.cylinder
    frames.append(int(robot.link_frame[tool]))
    offsets.append(robot.link_offset[tool] @ ws.held.tool_T_object)
    centres.append(np.zeros(3))
    rots.append(np.eye(3))
    halves.append(np.array([cyl.radius, cyl.radius, cyl.height / 2.0]))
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


def pack_obbs(centres: np.ndarray, rots: np.ndarray, halves: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    """Oriented boxes as rows of 15 numbers: centre (3), rotation row-major (9), half extents (3)."""
    n = len(centres)
    return np.concatenate([centres.reshape(n, 3), rots.reshape(n, 9), halves.reshape(n, 3)], axis=1).astype(dtype)


def obbs_meet_box(obb: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Separating-axis test of packed oriented boxes (N, 15) against one axis-aligned box (2, 3): bool (N,).

    The 15 axes of slrs.geometry.obb_overlaps_aabb, evaluated column by column on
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
    shelf = ws.scene.shelf_boxes
    shelf_c = np.stack([b.pose[:3, 3] for b in shelf]) if shelf else np.zeros((0, 3))
    shelf_r = np.stack([b.pose[:3, :3] for b in shelf]) if shelf else np.zeros((0, 3, 3))
    shelf_h = np.stack([b.half for b in shelf]) if shelf else np.zeros((0, 3))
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

    Relative to part p only the joints after p's frame move the held cylinder, so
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
    """Per element of a batch: may the held cylinder meet the shelf or a non-gripper arm part?

    Shelf: the held boxes inflated for world motion (they contain the continuous sweep).
    Arm part p: in p's frame p is still and the held cylinder sweeps within its box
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
    h = hashlib.sha256()
    for f in (Path(__file__), Path(__file__).with_name("bvh.py")):
        h.update(f.read_bytes())
    return h.hexdigest()


@dataclass
class _Blocked:
    """What one object blocks: elements met by arm boxes, and by held-cylinder boxes."""

    arm: np.ndarray
    held: np.ndarray


class Spite:
    """The dynamic roadmap over one workspace's roadmap; objects are upright cylinders named by the caller."""

    def __init__(self, ws: "Workspace", vol: Volumes, build_s: float, cached: bool) -> None:
        self.ws = ws
        self.vol = vol
        self.build_s = build_s
        self.cached = cached
        rm = ws.roadmap
        self.E, self.N = len(rm.edges), len(rm.nodes)
        self._objects: dict[str, np.ndarray] = {}
        self._blocked: dict[str, _Blocked] = {}
        n_el = self.E + self.N
        self._arm_count = np.zeros(n_el, np.int32)
        self._held_count = np.zeros(n_el, np.int32)
        # Exact-check results, per mode (0: empty arm, 1: holding): INVALID marks and checked-free marks.
        self._invalid = np.zeros((2, n_el), bool)
        self._verified = np.zeros((2, n_el), bool)
        self._static_invalid_held = np.zeros(n_el, bool)
        self._lengths = rm.lengths
        self._scratch = np.zeros(2 * (self.E + self.N), bool)  # blocked_by_box's marks, kept all False between calls
        self._cyl = ws.scene.cylinder
        root = np.stack([vol.tree.lo[0], vol.tree.hi[0]]).astype(float) if vol.tree.size else np.zeros((2, 3))
        self.bounds = root + np.array([[-WORKSPACE_MARGIN], [WORKSPACE_MARGIN]])
        self.stats: dict = {"updates": 0, "exact_checks": 0, "searches": 0, "candidates": 0, "boxes_tested": 0,
                            "build_s": build_s, "cached": cached, "tree_items": vol.tree.size,
                            "tree_nodes": vol.tree.nodes, "boxes": len(vol.obb)}

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def build(cls, ws: "Workspace", progress: ProgressFn = no_progress, use_cache: bool = True,
              chunk: int = CHUNK, substeps: int = SUBSTEPS) -> "Spite":
        """Build (or load from the cache, keyed on the workspace) the swept volumes and the tree.

        use_cache=False rebuilds without looking, and refreshes the cache with the result.
        """
        t0 = time.perf_counter()
        key = cache.make_key(ws.key, source_digest(), f"chunk={chunk}", f"substeps={substeps}")
        data = cache.load("spite", key) if use_cache else None
        if data is not None:
            return cls(ws, Volumes.from_arrays(data), float(data["build_s"]), True)
        vol = build_volumes(ws, chunk, progress, substeps)
        build_s = time.perf_counter() - t0
        cache.save("spite", key, {**vol.arrays(), "build_s": np.array(build_s)})
        return cls(ws, vol, build_s, False)

    # -- objects --------------------------------------------------------------------------------

    @property
    def objects(self) -> dict[str, np.ndarray]:
        """Current objects: name -> cylinder centre (3,) (a copy)."""
        return {k: v.copy() for k, v in self._objects.items()}

    def _check_centre(self, name: str, centre: np.ndarray) -> np.ndarray:
        try:
            c = np.asarray(centre, dtype=float)
        except (TypeError, ValueError):
            raise SpiteError(f"object {name!r}: centre {centre!r} is not a 3-vector of numbers") from None
        if c.shape != (3,):
            raise SpiteError(f"object {name!r}: centre must have shape (3,), got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise SpiteError(f"object {name!r}: centre {c.tolist()} is not finite")
        if np.any(c < self.bounds[0]) or np.any(c > self.bounds[1]):
            raise SpiteError(
                f"object {name!r}: centre {np.round(c, 3).tolist()} is far outside the workspace "
                f"(bounds {np.round(self.bounds, 2).tolist()})")
        return c

    def _check_name(self, name: str, present: bool) -> None:
        if not isinstance(name, str):
            raise SpiteError(f"object name must be a string, got {name!r}")
        if present and name not in self._objects:
            known = ", ".join(sorted(self._objects)) or "none"
            raise SpiteError(f"no object named {name!r} (objects: {known})")
        if not present and name in self._objects:
            raise SpiteError(f"object {name!r} already exists; use update() to move it")

    def add(self, name: str, centre: np.ndarray) -> None:
        """Place a new object and block the elements whose volumes it meets."""
        self._check_name(name, present=False)
        c = self._check_centre(name, centre)
        self._place(name, c)

    def update(self, name: str, centre: np.ndarray) -> None:
        """Move an object: release what it blocked, then block what it meets at the new centre."""
        self._check_name(name, present=True)
        c = self._check_centre(name, centre)
        self._release(name)
        self._place(name, c)

    def remove(self, name: str) -> None:
        """Take an object away, restoring the elements only it blocked."""
        self._check_name(name, present=True)
        self._release(name)
        del self._objects[name]

    def set_arrangement(self, centres: dict[str, np.ndarray]) -> None:
        """Add, move and remove objects so that exactly `centres` are present (all checked before any change)."""
        checked = {}
        for name, c in centres.items():
            if not isinstance(name, str):
                raise SpiteError(f"object name must be a string, got {name!r}")
            checked[name] = self._check_centre(name, c)
        for name in [n for n in self._objects if n not in checked]:
            self.remove(name)
        for name, c in checked.items():
            if name not in self._objects:
                self._place(name, c)
            elif not np.array_equal(self._objects[name], c):
                self._release(name)
                self._place(name, c)

    def blocked(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Elements (edges e, nodes E + n) object `name` blocks: by arm boxes, and by held-cylinder boxes."""
        self._check_name(name, present=True)
        blk = self._blocked[name]
        return blk.arm.copy(), blk.held.copy()

    def _place(self, name: str, c: np.ndarray) -> None:
        blk = self.blocked_by_box(self._cyl.aabb_at(c))
        self._arm_count[blk.arm] += 1
        self._held_count[blk.held] += 1
        # A new blocker may collide with what was checked free before.
        self._verified[:, blk.arm] = False
        self._verified[1, blk.held] = False
        self._blocked[name] = blk
        self._objects[name] = c
        self.stats["updates"] += 1

    def _release(self, name: str) -> None:
        blk = self._blocked.pop(name)
        self._arm_count[blk.arm] -= 1
        self._held_count[blk.held] -= 1
        # Exact results on elements this object blocked may have been due to it.
        for marks in (self._invalid, self._verified):
            marks[:, blk.arm] = False
            marks[1, blk.held] = False

    def blocked_by_box(self, box: np.ndarray) -> _Blocked:
        """Elements whose arm boxes, and whose held-cylinder boxes, meet an axis-aligned box (2, 3).

        Two rounds, because an element blocked by one box needs no more tests: first the
        middle box of every candidate chunk, then the other boxes of the chunks whose
        (element, arm-or-held) is still unblocked.
        """
        vol = self.vol
        box = np.asarray(box, dtype=float)
        items = vol.tree.query(box)
        K, S, h = len(vol.chunk_elem), vol.samples, vol.parts - 1
        part, ch = items // K, items % K
        key = vol.chunk_elem[ch] * 2 + (part == h)  # (element, arm 0 / held 1)
        start, stop = part * S + vol.chunk_start[ch], part * S + vol.chunk_stop[ch]
        mid = (start + stop - 1) // 2
        hit1 = obbs_meet_box(np.take(vol.obb, mid, axis=0), box)
        mark = self._scratch
        mark[key[hit1]] = True
        rest = ~mark[key]
        rows, owner = expand_ranges(start[rest], stop[rest])
        if len(rows):
            keep = rows != mid[rest][owner]
            rows, owner = rows[keep], owner[keep]
        hit2 = obbs_meet_box(np.take(vol.obb, rows, axis=0), box)
        mark[key[rest][owner[hit2]]] = True
        blocked = np.flatnonzero(mark)
        mark[blocked] = False
        self.stats["candidates"] = int(len(items))
        self.stats["boxes_tested"] = int(len(items) + len(rows))
        return _Blocked(blocked[blocked % 2 == 0] // 2, blocked[blocked % 2 == 1] // 2)

    # -- labels ---------------------------------------------------------------------------------

    def _labels(self, held: bool) -> np.ndarray:
        m = int(bool(held))
        blocked = self._arm_count > 0
        if held:
            blocked = blocked | (self._held_count > 0) | self.vol.held_static
        lab = np.where(blocked, UNKNOWN, VALID).astype(np.int8)
        invalid = self._invalid[m] | (self._static_invalid_held if held else False)
        lab[invalid] = INVALID
        return lab

    def edge_labels(self, held: bool = False) -> np.ndarray:
        """(E,) int8 label of every roadmap edge (for carrying the held cylinder if `held`)."""
        return self._labels(held)[: self.E]

    def node_labels(self, held: bool = False) -> np.ndarray:
        """(N,) int8 label of every roadmap node."""
        return self._labels(held)[self.E:]

    def likelihood(self, edges: list[int] | np.ndarray, held: bool = False) -> float:
        """Share of VALID edges among `edges` (1.0 for none): the paper's feasibility estimate."""
        edges = np.asarray(edges, dtype=int)
        if len(edges) == 0:
            return 1.0
        return float(np.mean(self.edge_labels(held)[edges] == VALID))

    # -- queries --------------------------------------------------------------------------------

    def _check_node(self, v: int, what: str) -> int:
        if not isinstance(v, (int, np.integer)) or not 0 <= int(v) < self.N:
            raise SpiteError(f"{what} node {v!r} is not a roadmap node (0..{self.N - 1})")
        return int(v)

    def _search(self, a: int, b: int, held: bool, trust_verified: bool) -> PathEstimate | None:
        lab = self._labels(held)
        elab = lab[: self.E]
        ok = elab != INVALID
        known = elab == VALID
        if trust_verified:
            known = known | self._verified[int(held)][: self.E]
        w = self._lengths * np.where(known, 1.0, 1.0 + UNKNOWN_PENALTY)
        w[~ok] = np.inf
        self.stats["searches"] += 1
        if a == b:
            return PathEstimate([a], [], 1.0, np.zeros(0, np.int8))
        rm = self.ws.roadmap
        path = rm.shortest_path(a, b, w)
        if path is None:
            return None
        edges = [rm.edge_of(u, v) for u, v in zip(path[:-1], path[1:])]
        labels = elab[edges]
        return PathEstimate(path, edges, float(np.mean(labels == VALID)), labels)

    def best_path(self, a: int, b: int, held: bool = False) -> PathEstimate | None:
        """The cheapest roadmap path a -> b, unknown edges costing (1 + UNKNOWN_PENALTY) x their length,
        invalid edges excluded; None if a and b are disconnected without the invalid edges."""
        a, b = self._check_node(a, "start"), self._check_node(b, "goal")
        return self._search(a, b, held, trust_verified=False)

    def validate_path(self, a: int, b: int, held: bool = False) -> ValidatedPath:
        """Semi-lazy validation: exact-check only the unknown edges of the best path, mark failures INVALID,
        search again, until a path is fully validated or none is left."""
        a, b = self._check_node(a, "start"), self._check_node(b, "goal")
        m = int(bool(held))
        checks = searches = 0
        while True:
            est = self._search(a, b, held, trust_verified=True)
            searches += 1
            if est is None:
                return ValidatedPath(None, checks, searches)
            if not est.edges:
                if self._node_free(a, held):
                    return ValidatedPath(est.nodes, checks, searches)
                return ValidatedPath(None, checks, searches)
            edges = np.asarray(est.edges)
            todo = edges[(est.labels == UNKNOWN) & ~self._verified[m][edges]]
            if len(todo) == 0:
                return ValidatedPath(est.nodes, checks, searches)
            free = self.exact_edges_free(todo, held)
            checks += len(todo)
            self._mark(todo, free, held)

    def exact_edges_free(self, edges: np.ndarray, held: bool = False) -> np.ndarray:
        """fcl check of roadmap edges against the current objects (and, if held, the held cylinder vs everything)."""
        rm, ws = self.ws.roadmap, self.ws
        edges = np.asarray(edges, dtype=int)
        objs = np.stack(list(self._objects.values())) if self._objects else np.zeros((0, 3))
        self.stats["exact_checks"] += len(edges)
        return ws.checker.edges_free(rm.nodes[rm.edges[edges, 0]], rm.nodes[rm.edges[edges, 1]], rm.resolution,
                                     objects=objs, held=ws.held if held else None,
                                     check_self=held, check_static=held)

    def _node_free(self, v: int, held: bool) -> bool:
        if self._labels(held)[self.E + v] == VALID:
            return True
        objs = np.stack(list(self._objects.values())) if self._objects else np.zeros((0, 3))
        return bool(self.ws.checker.configs_free(self.ws.roadmap.nodes[v][None], objs, self.ws.held if held else None,
                                                 check_self=held, check_static=held)[0])

    def _mark(self, edges: np.ndarray, free: np.ndarray, held: bool) -> None:
        m = int(bool(held))
        self._verified[m][edges[free]] = True
        bad = edges[~free]
        by_object = (self._arm_count[bad] > 0) | ((self._held_count[bad] > 0) if held else False)
        self._invalid[m][bad[by_object]] = True
        if held:
            # Held cylinder against the shelf or the arm: no object move can fix it.
            self._static_invalid_held[bad[~by_object]] = True
        else:
            self._invalid[m][bad[~by_object]] = True
