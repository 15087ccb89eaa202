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

import json
import time
from dataclasses import dataclass

import numpy as np

from slrs.core import cache
from slrs.core.progress import ProgressFn, no_progress
from slrs.geometry.bvh import AABBTree, build_tree
from slrs.geometry.obb import decode_obbs, encode_obbs
from slrs.spite.held_static import HeldStatic
from slrs.validity import sweep
from slrs.validity.interpolation import edge_steps, interpolate_many
from slrs.validity.sweep import Parts, robot_parts
from slrs.workspace import Workspace

CHUNK = 8  # samples per tree leaf item: smaller = tighter boxes but more items
SUBSTEPS = 2  # volume samples per roadmap-resolution step: more = thinner inflation, more boxes
LEAF_SIZE = 16  # tree items per leaf (measured best for chunked swept volumes)
PAD = 1e-5  # m added to every half extent: covers float32 storage and rounding
BUILD_CONFIGS = 40_000  # configurations per build batch (bounds peak memory)
CENTRE_UNIT = 2e-5  # m per step of a stored box centre's offset from its chunk's origin (range +-0.65 m)


def held_part(ws: Workspace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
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


def spite_parts(ws: Workspace) -> Parts:
    """The parts SPITE bounds: the arm bodies not covered by another body's box, then the held part (last)."""
    robot = ws.robot
    tool = robot.link_index(robot.tool_link)
    tool_T_part, c, R, h = held_part(ws)
    return robot_parts(robot, _uncovered(robot.bodies, ws.checker.held_excluded),
                       (robot.link_offset[tool] @ tool_T_part, c, R, h))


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
        C[p] = T_R @ parts.centre[p] + T_t
        R[p] = T_R @ parts.rot[p]
    return C, R


def axis_distances(F: np.ndarray, C: np.ndarray, R: np.ndarray, parts: Parts, axes: np.ndarray,
                   prismatic: np.ndarray) -> np.ndarray:
    """(N, dof, P): a bound on the distance of any point of part p's box from joint j's axis
    (`slrs.validity.sweep.axis_distances`, the bound the continuous-time checker uses, on SPITE's parts)."""
    return sweep.axis_distances(F, C, R, parts.frame, parts.half, axes, prismatic)


def motion_halves(F: np.ndarray, C: np.ndarray, R: np.ndarray, parts: Parts, axes: np.ndarray,
                  prismatic: np.ndarray, delta: np.ndarray, second: np.ndarray) -> np.ndarray:
    """(P, N, 3) half extents of part boxes that contain each part's sweep over half a step either side.

    Along the straight joint-space segment q(t) = q_s + t * delta (|t| <= 1/2, delta (N, dof) the signed
    joint change per volume step) a part moves, to first order, rigidly: its centre with velocity v and
    its frame with angular velocity w (the Jacobian times delta). In the box's own axes a point u of
    the box moves by t * (R^T v + R^T w x u), so axis k grows by |R^T v|_k / 2 plus the rotation's
    |w'_k1| h_k2 / 2 + |w'_k2| h_k1 / 2 -- directional, where the old bound grew every axis by the
    largest displacement of any point. `second` (N, P) bounds the Taylor remainder t^2/2 * |x''|.
    """
    N, dof, P = F.shape[0], len(axes), parts.count
    v = np.zeros((P, N, 3))
    w = np.zeros((P, N, 3))
    for j in range(dof):
        moved = np.nonzero(parts.frame > j)[0]
        if len(moved) == 0:
            continue
        z = F[:, j + 1, :3, :3] @ axes[j]  # (N, 3)
        dz = z * delta[:, j, None]
        if prismatic[j]:
            v[moved] += dz
            continue
        o = F[:, j + 1, :3, 3]
        v[moved] += np.cross(dz[None], C[moved] - o[None])
        w[moved] += dz[None]
    vl = np.abs(np.einsum("pnji,pnj->pni", R, v))  # in the box axes
    wl = np.abs(np.einsum("pnji,pnj->pni", R, w))
    h = parts.half[:, None, :]
    rot = np.stack([wl[..., 1] * h[..., 2] + wl[..., 2] * h[..., 1],
                    wl[..., 2] * h[..., 0] + wl[..., 0] * h[..., 2],
                    wl[..., 0] * h[..., 1] + wl[..., 1] * h[..., 0]], axis=-1)
    return h + 0.5 * (vl + rot) + second.T[:, :, None]


def second_order(adq: np.ndarray, parts: Parts) -> np.ndarray:
    """(n, P): a bound on (1/2)^2 / 2 * |x''| for any point of part p along a step with |delta| = adq (n, dof).

    For revolute joints j, m before the part, |d2x/dq_j dq_m| <= 2 * (distance of x from joint
    max(j, m)'s origin) <= 2 * reach[max(j, m)]; slides contribute at most 1 (reach is 1 there).
    """
    dof = adq.shape[1]
    jm = np.maximum.outer(np.arange(dof), np.arange(dof))
    M = parts.reach[jm]  # (dof, dof, P)
    return 2.0 * np.einsum("nj,nm,jmp->np", adq, adq, M) / 8.0


@dataclass
class Volumes:
    """The outer approximations of one roadmap, as flat arrays.

    Sample s (edges' intermediates first, then one per node) and part p have
    their box at row p * S + s, stored compactly (slrs.geometry.obb.encode_obbs:
    centre offset from its chunk's origin, quaternion, half extents beyond the
    part's own; decode with boxes()). A chunk is a run of samples of one
    element; tree item p * K + k is chunk k of part p.
    """

    origin: np.ndarray  # (P*K, 3) float32 centre origin of each tree item (part p, chunk k at p * K + k)
    offset: np.ndarray  # (P*S, 3) int16 centre - origin of its chunk, in steps of centre_unit
    quat: np.ndarray  # (P*S, 3) int16, smallest-three quaternion (slrs.geometry.obb.quat_pack)
    extra: np.ndarray  # (P*S, 3) uint8, half extents beyond base[p] in steps of unit[p] (inflation, padding)
    base: np.ndarray  # (P, 3) float64, each part's own half extents
    unit: np.ndarray  # (P,) float64 metres per step of `extra`
    chunk_start: np.ndarray  # (K,) int32 first sample of each chunk
    chunk_stop: np.ndarray  # (K,) int32
    chunk_elem: np.ndarray  # (K,) int32 element: edge e, or E + node n
    held_static: np.ndarray  # (E+N,) int8 held part vs shelf and arm: STATIC_FREE, STATIC_UNKNOWN or STATIC_HIT
    tree: AABBTree
    samples: int  # S
    parts: int  # P
    tree_s: float = 0.0  # time spent building the tree (the rest of a build is the boxes)
    centre_unit: float = CENTRE_UNIT

    _FIELDS = ("origin", "offset", "quat", "extra", "base", "unit", "chunk_start", "chunk_stop", "chunk_elem",
               "held_static")

    @property
    def boxes_count(self) -> int:
        return len(self.offset)

    def boxes(self, rows: np.ndarray | slice) -> np.ndarray:
        """Decoded packed float64 boxes (n, 15) of the given rows (see slrs.geometry.obb.pack_obbs)."""
        idx = np.arange(len(self.offset))[rows] if isinstance(rows, slice) else np.asarray(rows, dtype=np.int64)
        part = idx // self.samples
        chunk = np.searchsorted(self.chunk_start, idx - part * self.samples, side="right") - 1
        return decode_obbs(self.origin[part * len(self.chunk_elem) + chunk], self.offset[idx], self.centre_unit,
                           self.quat[idx], self.extra[idx], self.base[part], self.unit[part, None])

    @property
    def nbytes(self) -> int:
        """Bytes of every array (what the cache file holds, before the zip container's few bytes)."""
        return int(sum(a.nbytes for a in self.arrays().values()))

    def arrays(self) -> dict[str, np.ndarray]:
        d = {k: getattr(self, k) for k in self._FIELDS}
        d["shape"] = np.array([self.samples, self.parts])
        d["tree_s"] = np.array(self.tree_s)
        d["centre_unit"] = np.array(self.centre_unit)
        d.update(self.tree.arrays("tree_"))
        return d

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> Volumes:
        S, P = (int(x) for x in d["shape"])
        return cls(*(d[k] for k in cls._FIELDS), AABBTree.from_arrays(d, "tree_"), S, P,  # type: ignore[arg-type,call-arg]
                   float(d["tree_s"]), float(d["centre_unit"]))


def build_volumes(ws: Workspace, chunk: int = CHUNK, progress: ProgressFn = no_progress,
                  substeps: int = SUBSTEPS) -> Volumes:
    """Inflated per-sample part boxes for every edge and node, their chunks, and the AABB tree over chunks."""
    rm, robot = ws.roadmap, ws.robot
    parts = spite_parts(ws)
    P = parts.count
    E, N = len(rm.edges), len(rm.nodes)
    Qa, Qb = rm.nodes[rm.edges[:, 0]], rm.nodes[rm.edges[:, 1]]
    steps = edge_steps(Qa, Qb, rm.resolution / substeps) if E else np.zeros(0, int)
    counts = np.concatenate([steps + 1, np.ones(N, int)])  # samples per element
    S = int(counts.sum())
    elem_first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    # Per-step joint motion of every element (zero for nodes) and the second-order term of the
    # scalar bound: how far joints after j can move a part relative to joint j's axis within one step.
    delta = np.zeros((E + N, robot.dof))
    if E:
        delta[:E] = (Qb - Qa) / steps[:, None]
    dq = np.abs(delta)
    later = np.cumsum((dq[:, :, None] * parts.reach[None])[:, ::-1], axis=1)[:, ::-1]  # (E+N, dof, P) sum m>=j
    drift = np.concatenate([later[:, 1:], np.zeros_like(later[:, :1])], axis=1)  # sum over m > j
    second = second_order(dq, parts)  # (E+N, P)
    # Fixed-point step of each part's stored extra half extents: the scalar bound with reach in place
    # of the axis distances is an upper bound on any inflation, 1 mm covers the encoding's slack.
    top = 0.5 * (dq[:, :, None] * (parts.reach[None] + drift)).sum(axis=1).max(axis=0, initial=0.0)
    unit = (top + PAD + 1e-3) / 250.0  # (P,)
    offset = np.empty((P * S, 3), np.int16)
    quat = np.empty((P * S, 3), np.int16)
    extra = np.empty((P * S, 3), np.uint8)
    held_static = np.zeros(E + N, np.int8)
    # Chunks: runs of `chunk` samples within one element; their bounds are the tree's items.
    nchunk = -(-counts // chunk)
    chunk_elem = np.repeat(np.arange(E + N), nchunk)
    within = np.arange(len(chunk_elem)) - np.repeat(np.cumsum(nchunk) - nchunk, nchunk)
    chunk_start = elem_first[chunk_elem] + within * chunk
    chunk_stop = np.minimum(chunk_start + chunk, elem_first[chunk_elem] + counts[chunk_elem])
    K = len(chunk_elem)
    ilo = np.empty((P * K, 3))
    ihi = np.empty((P * K, 3))
    origin = np.empty((P * K, 3), np.float32)
    static = HeldStatic(ws, parts, PAD, held_part(ws)[0])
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
        grow = 0.5 * (dq[owner][:, :, None] * (r + drift[owner])).sum(axis=1) + PAD  # (n, P) any point, any way
        H = parts.half[:, None, :] + grow.T[:, :, None]  # (P, n, 3)
        # Two boxes on the same axes that both contain the sweep: so does their intersection.
        Hd = motion_halves(F, C, R, parts, robot.joint_axes, robot.joint_prismatic, delta[owner], second[owner]) + PAD
        Hs = np.minimum(H, Hd)
        k0, k1 = np.searchsorted(chunk_elem, [lo_e, hi_e])
        local = chunk_start[k0:k1] - s0
        n_in = np.diff(np.append(local, len(Q)))  # samples per chunk of the batch
        for p in range(P):
            at = slice(p * S + rows.start, p * S + rows.stop)
            # Each chunk's boxes store their centres relative to the chunk's mean centre.
            o = (np.add.reduceat(C[p], local, axis=0) / n_in[:, None]).astype(np.float32)
            origin[p * K + k0:p * K + k1] = o
            o_rows = np.repeat(o, n_in, axis=0)
            offset[at], quat[at], extra[at] = encode_obbs(C[p], R[p], Hs[p], parts.half[p], unit[p], o_rows,
                                                          CENTRE_UNIT)
            X = decode_obbs(o_rows, offset[at], CENTRE_UNIT, quat[at], extra[at], parts.half[p], unit[p])
            ext = np.einsum("nij,nj->ni", np.abs(X[:, 3:12].reshape(-1, 3, 3)), X[:, 12:15])
            ilo[p * K + k0:p * K + k1] = np.minimum.reduceat(X[:, :3] - ext, local, axis=0)
            ihi[p * K + k0:p * K + k1] = np.maximum.reduceat(X[:, :3] + ext, local, axis=0)
        rel = _relative_bounds(dq[owner], r, drift[owner], parts, static.frames())
        held_static[el] = static.resolve(F, grow[:, -1], rel, owner - lo_e, el)
        progress("spite: swept volumes", int(hi_e), E + N)
    progress("spite: AABB tree", 0, 1)
    t0 = time.perf_counter()
    tree = build_tree(ilo, ihi, leaf_size=LEAF_SIZE)
    progress("spite: AABB tree", 1, 1)
    i32 = np.int32
    return Volumes(origin, offset, quat, extra, parts.half.astype(np.float64), unit, chunk_start.astype(i32),
                   chunk_stop.astype(i32), chunk_elem.astype(i32), held_static, tree, S, P, time.perf_counter() - t0)


def _element_samples(nodes: np.ndarray, edges: np.ndarray, resolution: float,
                     el: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Samples of the consecutive elements `el` (edges 0..E-1, then nodes) in order, with the owning element of each."""
    E = len(edges)
    e, v = el[el < E], el[el >= E]
    Qe, oe = interpolate_many(nodes[edges[e, 0]], nodes[edges[e, 1]], resolution)
    return np.vstack([Qe, nodes[v - E]]), np.concatenate([e[oe], v])


def _relative_bounds(dq: np.ndarray, r: np.ndarray, drift: np.ndarray, parts: Parts,
                     frames: list[int]) -> dict[int, np.ndarray]:
    """Per FK frame f: (n,) how far any point of the held part moves relative to frame f within half a step.

    Relative to a link on frame f only the joints after it move the held object, so this is much
    smaller than the held part's motion in the world.
    """
    h = parts.count - 1
    return {f: 0.5 * np.einsum("nj,nj->n", dq[:, f:], r[:, f:, h] + drift[:, f:, h]) + PAD for f in frames}


# The packages (walked, every module) whose code decides the volumes: the boxes and their bounds (geometry,
# model, validity.sweep), the held object's static answers (validity.continuous) and the build itself.
BUILD_SOURCES = ("slrs.geometry", "slrs.model", "slrs.validity", "slrs.spite")


def volumes_key(ws: Workspace, chunk: int, substeps: int) -> str:
    """Cache key of a build: the inputs as arrays (roadmap nodes, edges and resolution; the robot's kinematics
    and bodies; the held object; the shelf; the motion checker's settings) and the source of every module of
    BUILD_SOURCES. The workspace key itself is not part of it: the planner code and the objects' size, which
    it covers too, change no swept box."""
    rm, robot = ws.roadmap, ws.robot
    arrays: list = [CENTRE_UNIT, rm.nodes, rm.edges, rm.resolution, robot.base_pose, robot.joint_fixed,
                    robot.joint_axes, robot.joint_prismatic, robot.link_frame, robot.link_offset,
                    robot.link_index(robot.tool_link), robot.lower, robot.upper, ws.checker.held_excluded,
                    chunk, substeps, PAD, LEAF_SIZE, ws.motion.margin, json.dumps(sorted(ws.motion.supports)),
                    ws.motion.resolution]
    for b in robot.bodies:
        arrays += [b.frame, b.offset, b.obb_centre, b.obb_rot, b.obb_half, b.mesh.vertices, b.mesh.faces]
    for k in ws.held_kinds():  # every way of holding: shape and pose in the tool frame
        arrays += [json.dumps(k.shape.to_dict(), sort_keys=True), k.tool_T_object]
    for st in ws.scene.statics:
        arrays += [json.dumps(st.shape.to_dict(), sort_keys=True), st.pose]
    return cache.make_key("spite-volumes", cache.array_digest(*arrays), cache.source_digest(*BUILD_SOURCES))
