"""SPITE's update kernel: which (element, arm-or-held) pairs have a swept box that meets an object's box.

Two engines, one geometry: both walk the AABB tree over chunk bounds, decode the
compact boxes of candidate chunks (slrs.geometry.obb.quat_unpack, quat_rotation) and
run the separating-axis test of slrs.geometry.obb (all 15 axes).

- compiled (numba, when importable): one call per object move (move_keys) that
  releases the object's old keys, descends the tree, collects candidate chunks in
  batches, tests every candidate's middle box and then the other boxes of those
  whose (element, arm/held) is still unblocked, stopping at a chunk's first meeting
  box, with the 15 axes in groups, in the order that rejects soonest (apart), then
  updates the blocker counts and exact-check marks. No Python per candidate or per
  element. It reads a packed copy of the volumes laid out for the walk (`packed`):
  the update is bound by memory latency, so what one step reads sits together.
- numpy (fallback, or SLRS_NUMBA=0): the tree query, then the middle box of
  every candidate chunk, then the other boxes of chunks still unblocked, as
  whole-array operations. About 1 ms per update.

numba was chosen over a C extension because it ships manylinux/macOS/Windows
wheels for the Pythons and numpy versions we support, so `pip install` needs no
compiler, and the kernel stays Python source that the fallback shares.
"""

from __future__ import annotations

import hashlib
import inspect
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from slrs.geometry.bvh import AABBTree, by_depth, expand_ranges
from slrs.geometry.obb import (
    QUAT_SCALE,
    edge_axes_apart,
    face_axes_apart,
    obbs_meet_box,
    quat_rotation,
    quat_unpack,
    world_axes_apart,
)
from slrs.spite.volumes import Volumes

EPS = 1e-6  # widening of the 9 edge-pair axes, as in obbs_meet_box
_unpack: Any = None  # the compiled geometry, set by _compile (numba resolves them at compile time)
_test_c: Any = None
_outside_c: Any = None
_rot: Any = None
_apart_c: Any = None
_blocked_c: Any = None
_faces_c: Any = None
_world_c: Any = None
_edges_c: Any = None


def load_numba() -> Any:
    """numba, unless it is not installed or SLRS_NUMBA turns it off (then the numpy engines run)."""
    if os.environ.get("SLRS_NUMBA", "1").strip().lower() in ("0", "false", "no", "off"):
        return None
    try:
        import numba
    except ImportError:
        return None
    return numba


def apart(d0: float, d1: float, d2: float, r00: float, r01: float, r02: float, r10: float, r11: float, r12: float,
          r20: float, r21: float, r22: float, h0: float, h1: float, h2: float, b0: float, b1: float,
          b2: float) -> bool:
    """The separating-axis test of slrs.geometry.obb for scalars in compiled loops: the same 15 inequalities
    (its face, world and edge-pair axes), group by group with an early exit, in the order that rejects
    SPITE's candidates soonest (the oriented box's own axes, then the world's, then the 9 edge pairs).
    Compiled only (the obb tests it calls are set by _compile)."""
    if _faces_c(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, h0, h1, h2, b0, b1, b2):
        return True
    if _world_c(d0, d1, d2, abs(r00), abs(r01), abs(r02), abs(r10), abs(r11), abs(r12), abs(r20), abs(r21),
                abs(r22), h0, h1, h2, b0, b1, b2):
        return True
    return _edges_c(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, h0, h1, h2, b0, b1, b2, EPS)


def _unpack_sqrt(c0: int, c1: int, c2: int) -> tuple[float, float, float, float]:
    """slrs.geometry.obb.quat_unpack for compiled scalars, its square root spelt math.sqrt: numpy computes
    `m ** 0.5` on arrays as the (correctly rounded) square root, numba as a general power about 20 ns
    slower per box. Same values (tests/lib/test_spite.py compares them on every branch)."""
    idx = (c0 & 1) + 2 * (c1 & 1)
    a = (c0 >> 1) / QUAT_SCALE
    b = (c1 >> 1) / QUAT_SCALE
    c = (c2 >> 1) / QUAT_SCALE
    m = (1.0 - a * a - b * b - c * c)
    m = (m + abs(m)) * 0.5
    m = math.sqrt(m)
    return (a + (m - a) * (idx == 0), b + (a - b) * (idx == 0) + (m - b) * (idx == 1),
            b + (m - b) * (idx == 2) + (c - b) * (idx == 3), c + (m - c) * (idx == 3))


def _box_frame(bx: np.ndarray, base: np.ndarray, unit: np.ndarray, row: int, part: int) -> tuple[float, ...]:
    """Half extents and rotation (row-major) of packed box `row` of part `part`, decoded as stored."""
    e01 = np.int64(bx[row, 6]) & 0xFFFF  # two uint8 extra half extents packed in one int16
    h0 = base[part, 0] + (e01 & 255) * unit[part]
    h1 = base[part, 1] + (e01 >> 8) * unit[part]
    h2 = base[part, 2] + bx[row, 7] * unit[part]
    x, y, z, w = _unpack(np.int64(bx[row, 3]), np.int64(bx[row, 4]), np.int64(bx[row, 5]))
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rot(x, y, z, w)
    return h0, h1, h2, r00, r01, r02, r10, r11, r12, r20, r21, r22


def _box_meets(pf: np.ndarray, bx: np.ndarray, base: np.ndarray, unit: np.ndarray, cu: float, pos: int, row: int,
               part: int, qc: np.ndarray, qh: np.ndarray) -> bool:
    """Does box `row` of the packed boxes (chunk at tree position `pos`) meet the query box (centre qc, half qh)?"""
    h0, h1, h2, r00, r01, r02, r10, r11, r12, r20, r21, r22 = _box_frame(bx, base, unit, row, part)
    d0 = (np.float64(pf[pos, 0]) + bx[row, 0] * cu) - qc[0]
    d1 = (np.float64(pf[pos, 1]) + bx[row, 1] * cu) - qc[1]
    d2 = (np.float64(pf[pos, 2]) + bx[row, 2] * cu) - qc[2]
    return not _apart_c(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, h0, h1, h2, qh[0], qh[1], qh[2])


def _outside(pf: np.ndarray, ba: np.ndarray, pos: int, row: int, box: np.ndarray) -> bool:
    """Is box `row`'s world bounding box (uint8 steps of its chunk's bounds, decoded outward) clear of `box`?
    A cheap first test: it settles most boxes that miss without decoding their rotation."""
    l0, l1, l2 = np.float64(pf[pos, 6]), np.float64(pf[pos, 7]), np.float64(pf[pos, 8])
    s0, s1, s2 = np.float64(pf[pos, 9]), np.float64(pf[pos, 10]), np.float64(pf[pos, 11])
    return (l0 + ba[row, 0] * s0 > box[1, 0] or l1 + ba[row, 1] * s1 > box[1, 1] or l2 + ba[row, 2] * s2 > box[1, 2]
            or l0 + ba[row, 3] * s0 < box[0, 0] or l1 + ba[row, 4] * s1 < box[0, 1]
            or l2 + ba[row, 5] * s2 < box[0, 2])


def _test(cand: np.ndarray, n: int, pf: np.ndarray, pi: np.ndarray, bx: np.ndarray, ba: np.ndarray, base: np.ndarray,
          unit: np.ndarray, cu: float, box: np.ndarray, qc: np.ndarray, qh: np.ndarray, mark: np.ndarray,
          out: np.ndarray, n_out: int) -> tuple[int, int, int]:
    """Test candidate chunks cand[:n] (tree positions): their keys go to out[n_out:] (marked); returns
    (n_out, boxes tested, touch).

    Two passes first only read what the tests will need (the candidates' records, then their middle boxes'
    bounds and marks): no load there waits on another, so the memory system fetches them all at once instead
    of one cache miss per candidate in turn. `touch` sums what they read, so the compiler keeps the loads.
    Then every candidate's middle box, and only then the other boxes of candidates still unblocked: a
    chunk that misses costs all its boxes, and most misses belong to an element another chunk blocks.
    Each box is first tested by its world bounding box (_outside), then by the separating axes."""
    touch = 0
    for i in range(n):
        touch += pi[cand[i], 5]
    for i in range(n):
        pos = cand[i]
        touch += ba[pi[pos, 4] + ((pi[pos, 5] & 255) - 1) // 2, 0] + mark[pi[pos, 3]]
    n_boxes = 0
    for i in range(n):
        pos = cand[i]
        key = pi[pos, 3]
        if mark[key]:
            continue
        mid = pi[pos, 4] + ((pi[pos, 5] & 255) - 1) // 2
        if _outside_c(pf, ba, pos, mid, box):
            continue
        n_boxes += 1
        if _box_meets(pf, bx, base, unit, cu, pos, mid, pi[pos, 5] >> 8, qc, qh):
            mark[key] = True
            out[n_out] = key
            n_out += 1
    for i in range(n):
        pos = cand[i]
        key = pi[pos, 3]
        if mark[key]:
            continue
        r0 = pi[pos, 4]
        nr = pi[pos, 5] & 255
        part = pi[pos, 5] >> 8
        mid = r0 + (nr - 1) // 2
        for row in range(r0, r0 + nr):
            if row != mid and not _outside_c(pf, ba, pos, row, box):
                n_boxes += 1
                if _box_meets(pf, bx, base, unit, cu, pos, row, part, qc, qh):
                    mark[key] = True
                    out[n_out] = key
                    n_out += 1
                    break
    return n_out, n_boxes, touch


CANDIDATES = 1024  # candidate chunks collected before they are tested (one batch of parallel memory reads)


def _blocked(nf: np.ndarray, ni: np.ndarray, lq: np.ndarray, ib: np.ndarray, pf: np.ndarray, pi: np.ndarray,
             bx: np.ndarray, ba: np.ndarray, base: np.ndarray, unit: np.ndarray, cu: float, box: np.ndarray,
             mark: np.ndarray, out: np.ndarray) -> tuple[int, int, int, int]:
    """Keys (unsorted, in out[:n]) of the (element, arm/held) pairs with a box meeting `box` (2, 3) float64,
    the numbers of candidate chunks and of boxes tested, and `touch` (see _test), on the layout of `packed`.
    The float32 bounds are compared as float64, exactly. `mark` is left all False."""
    qlo0, qlo1, qlo2 = box[0, 0], box[0, 1], box[0, 2]
    qhi0, qhi1, qhi2 = box[1, 0], box[1, 1], box[1, 2]
    qc = (box[0] + box[1]) / 2.0
    qh = (box[1] - box[0]) / 2.0
    stack = np.empty(128, np.int64)
    cand = np.empty(CANDIDATES, np.int64)
    stack[0] = 0
    top = 1
    n_cand = 0
    n_out = 0
    n_items = 0
    n_boxes = 0
    touch = 0
    while top > 0:
        top -= 1
        node = stack[top]
        if (nf[node, 0] > qhi0 or nf[node, 1] > qhi1 or nf[node, 2] > qhi2
                or nf[node, 3] < qlo0 or nf[node, 4] < qlo1 or nf[node, 5] < qlo2):
            continue
        if ni[node, 6] >= 0:  # first child on top: visited first
            stack[top] = ni[node, 7]
            stack[top + 1] = ni[node, 6]
            top += 2
            continue
        l0, l1, l2, s0, s1, s2 = lq[node, 0], lq[node, 1], lq[node, 2], lq[node, 3], lq[node, 4], lq[node, 5]
        for pos in range(ni[node, 8], ni[node, 9]):  # the leaf's item bounds, decoded outward (see packed)
            if (l0 + ib[pos, 0] * s0 > qhi0 or l1 + ib[pos, 1] * s1 > qhi1 or l2 + ib[pos, 2] * s2 > qhi2
                    or l0 + ib[pos, 3] * s0 < qlo0 or l1 + ib[pos, 4] * s1 < qlo1 or l2 + ib[pos, 5] * s2 < qlo2):
                continue
            n_items += 1
            cand[n_cand] = pos
            n_cand += 1
            if n_cand == CANDIDATES:
                n_out, nb, t = _test_c(cand, n_cand, pf, pi, bx, ba, base, unit, cu, box, qc, qh, mark, out, n_out)
                n_boxes += nb
                touch += t
                n_cand = 0
    n_out, nb, t = _test_c(cand, n_cand, pf, pi, bx, ba, base, unit, cu, box, qc, qh, mark, out, n_out)
    for i in range(n_out):
        mark[out[i]] = False
    return n_out, n_items, n_boxes + nb, touch + t


def _clear(keys: np.ndarray, count: np.ndarray, step: int, invalid: np.ndarray, verified: np.ndarray,
           release: bool) -> None:
    """Label bookkeeping of keys (element * 2 + held) an object starts (step 1) or stops (-1) blocking:
    the per-key blocker counts, and the exact-check marks (rows: 0 empty arm, 1.. ways of holding) that
    the change may invalidate (a new blocker: checked-free; a leaving one: also found-colliding)."""
    rows = verified.shape[0]
    for i in range(len(keys)):
        k = keys[i]
        count[k] += step
        e = k >> 1
        for r in range(k & 1, rows):
            verified[r, e] = False
            if release:
                invalid[r, e] = False


def _move(nf: np.ndarray, ni: np.ndarray, lq: np.ndarray, ib: np.ndarray, pf: np.ndarray, pi: np.ndarray,
          bx: np.ndarray, ba: np.ndarray, base: np.ndarray, unit: np.ndarray, cu: float, box: np.ndarray,
          mark: np.ndarray, out: np.ndarray, old: np.ndarray, count: np.ndarray, invalid: np.ndarray,
          verified: np.ndarray, place: bool) -> tuple[int, int]:
    """One object move in one call: release `old` keys, then (if `place`) block what meets `box`;
    returns the number of new keys, sorted in out[:n]."""
    _clear(old, count, -1, invalid, verified, True)
    if not place:
        return 0, 0
    n, _, _, touch = _blocked_c(nf, ni, lq, ib, pf, pi, bx, ba, base, unit, cu, box, mark, out)
    out[:n].sort()
    _clear(out[:n], count, 1, invalid, verified, False)
    return n, touch


def _bounds(pf: np.ndarray, pi: np.ndarray, bx: np.ndarray, base: np.ndarray, unit: np.ndarray, cu: float,
            ba: np.ndarray) -> int:
    """Compiled _bounds_numpy, decoding each box as the kernel does; returns how many bounds fail to fit."""
    bad = 0
    for pos in range(len(pi)):
        part = pi[pos, 5] >> 8
        for row in range(pi[pos, 4], pi[pos, 4] + (pi[pos, 5] & 255)):
            h0, h1, h2, r00, r01, r02, r10, r11, r12, r20, r21, r22 = _box_frame(bx, base, unit, row, part)
            e = (abs(r00) * h0 + abs(r01) * h1 + abs(r02) * h2, abs(r10) * h0 + abs(r11) * h1 + abs(r12) * h2,
                 abs(r20) * h0 + abs(r21) * h1 + abs(r22) * h2)
            for k in range(3):
                c = np.float64(pf[pos, k]) + bx[row, k] * cu
                lo = np.float64(pf[pos, 6 + k])
                st = np.float64(pf[pos, 9 + k])
                kl = 0.0
                kh = 0.0
                if st > 0:
                    kl = min(max(np.floor((c - e[k] - lo) / st) - 1.0, 0.0), 255.0)
                    kh = min(max(np.ceil((c + e[k] - lo) / st) + 1.0, 0.0), 255.0)
                if lo + kl * st > c - e[k] or lo + kh * st < c + e[k]:
                    bad += 1
                ba[row, k] = np.uint8(kl)
                ba[row, 3 + k] = np.uint8(kh)
    return bad


# The compiled engine. These are plain Python functions (never called uncompiled); numba compiles
# them at first use and caches the machine code on disk, named after the source of the geometry they
# inline from slrs.geometry.obb (compiled_tag), because numba only notices edits to this file.


# What the compiled kernels inline from slrs.geometry.obb.
INLINED: tuple[Callable[..., Any], ...] = (quat_unpack, quat_rotation, face_axes_apart, world_axes_apart,
                                          edge_axes_apart)


def compiled_tag(*funcs: Any) -> str:
    """Ten hex digits naming compiled code after the source of the functions it inlines from other modules
    (INLINED and `funcs`): numba's disk cache only notices edits to the file of the function it compiles."""
    text = "".join(inspect.getsource(f) for f in (*INLINED, *funcs)) + repr(QUAT_SCALE)
    return hashlib.sha256(text.encode()).hexdigest()[:10]


def _compile(numba: Any) -> tuple[Callable[..., Any], ...]:
    """Compile the kernels (cached across processes); module-level functions, so numba can cache them."""
    g = globals()
    tag = compiled_tag()
    g["_faces_c"] = numba.njit(inline="always")(face_axes_apart)
    g["_world_c"] = numba.njit(inline="always")(world_axes_apart)
    g["_edges_c"] = numba.njit(inline="always")(edge_axes_apart)
    g["_unpack"] = numba.njit(inline="always")(_unpack_sqrt)
    g["_rot"] = numba.njit(inline="always")(quat_rotation)
    g["_apart_c"] = numba.njit(inline="always")(apart)
    g["_box_frame"] = numba.njit(inline="always")(_box_frame)
    g["_box_meets"] = numba.njit(inline="always")(_box_meets)
    g["_test_c"] = numba.njit(inline="always")(_test)
    g["_outside_c"] = numba.njit(inline="always")(_outside)
    g["_clear"] = numba.njit(inline="always")(_clear)
    out = []
    for f in (_blocked, _move, _bounds):
        f.__qualname__ = f"{f.__name__}_{tag}"
        out.append(numba.njit(cache=True, nogil=True)(f))
        if f is _blocked:
            g["_blocked_c"] = out[-1]
    return tuple(out)


_numba = load_numba()
_blocked_compiled: Any
_move_compiled: Any
_bounds_compiled: Any
_blocked_compiled, _move_compiled, _bounds_compiled = _compile(_numba) if _numba is not None else (None, None, None)
ENGINE = "numba" if _blocked_compiled is not None else "numpy"


def _tree_args(vol: Volumes) -> tuple:
    """The packed arrays the compiled kernels read, in their order (kept on the volumes: packed once)."""
    args = vol.__dict__.get("_packed")
    if args is None:
        args = packed(vol)
        vol.__dict__["_packed"] = args
    return args


def packed_nbytes(vol: Volumes) -> int:
    """Bytes of the compiled kernel's packed copy of `vol` (0 until an update has built it)."""
    args = vol.__dict__.get("_packed") or ()
    return int(sum(a.nbytes for a in args if isinstance(a, np.ndarray) and a.base is None))


def packed(vol: Volumes) -> tuple:
    """The volumes and their tree laid out for the compiled walk: what one step of it reads is adjacent.

    The update is bound by memory latency, not arithmetic: between two moves other work (in the bench, the
    DRMs' maps) evicts the caches, and the stored layout spreads one candidate chunk over nine arrays (item
    bounds, item id, element, first and last sample, origin; each box's offset, quaternion and extra half
    extents). Packed, in tree order:

    - nodes (n, 10) float32 [lo 3, hi 3, then as int32: child 0, child 1, first, last tree position], in
      depth-first pre-order: the walk (first child first) moves forward through them, as through the items;
    - item bounds (n, 6) uint8 [lo 3, hi 3], what the walk scans (a quarter of the float32 bytes), in steps of
      their leaf's box: leaf (nodes, 6) float64 [lo 3, step 3]; lo + k * step rounded outward, so a chunk
      is never dropped that its float32 bounds keep (it only lets a few more reach the exact box test);
    - what a candidate item needs (n, 12) float32 [origin 3, then as int32: key (element * 2 + held), first
      packed box, boxes | part << 8, then the chunk's float32 bounds' lo 3 and a step 3];
    - boxes (b, 8) int16 [offset 3, quaternion 3, extra half extents 0 and 1 as one uint16, extra 2], each
      chunk's boxes together and in the order of the chunks' tree positions, so a leaf's boxes are close too;
    - each box's world bounding box (b, 6) uint8 in steps of its chunk's bounds, rounded outward and one
      step wider (a first test that needs no rotation: most boxes that miss fail it).

    About 22 bytes per box and 54 per item more in memory (not on disk): built when first needed.
    Returns (nodes_f, nodes_i, leaf, item_bounds, items_f, items_i, boxes, box_bounds, base, unit,
    centre_unit), nodes_i and items_i being int32 views of nodes_f and items_f.
    """
    t = vol.tree
    K, S, held = len(vol.chunk_elem), int(vol.samples), int(vol.parts) - 1
    if vol.boxes_count >= 2**31 or t.size >= 2**31:
        raise ValueError(f"volumes too large for the compiled kernel: {vol.boxes_count} boxes, {t.size} items")
    pre = preorder(t.children)
    nf = np.empty((t.nodes, 10), np.float32)
    ni = nf.view(np.int32)
    nf[pre, 0:3], nf[pre, 3:6] = t.lo, t.hi
    ni[pre, 6:8] = np.where(t.children >= 0, pre[np.maximum(t.children, 0)], -1)
    ni[pre, 8], ni[pre, 9] = t.start, t.stop
    item = t.order.astype(np.int64)
    part = item // K
    ch = item - part * K
    first = part * S + vol.chunk_start[ch]
    n_rows = (vol.chunk_stop[ch] - vol.chunk_start[ch]).astype(np.int64)
    if len(n_rows) and n_rows.max() > 255:
        raise ValueError(f"chunks of up to 255 samples fit the compiled kernel's layout, got {int(n_rows.max())}")
    lq, ib = _quantised_bounds(t, pre)
    pf = np.empty((t.size, 12), np.float32)
    pi = pf.view(np.int32)
    pf[:, 0:3] = vol.origin[item]
    pi[:, 3] = vol.chunk_elem[ch].astype(np.int64) * 2 + (part == held)
    pi[:, 4] = np.cumsum(n_rows) - n_rows
    pi[:, 5] = n_rows | (part << 8)
    rows, _ = expand_ranges(first, first + n_rows)
    bx = np.empty((len(rows), 8), np.int16)
    bx[:, 0:3], bx[:, 3:6] = vol.offset[rows], vol.quat[rows]
    extra = vol.extra[rows].astype(np.uint16)
    bx[:, 6] = (extra[:, 0] | (extra[:, 1] << 8)).view(np.int16)
    bx[:, 7] = extra[:, 2]
    base, unit = np.ascontiguousarray(vol.base, dtype=np.float64), np.ascontiguousarray(vol.unit, dtype=np.float64)
    ba = _box_bounds(vol, t, pf, pi, bx, base, unit)
    return (nf, ni, lq, ib, pf, pi, bx, ba, base, unit, float(vol.centre_unit))


BOUNDS_BATCH = 500_000  # boxes decoded at a time by _bounds_numpy (bounds its memory)
FRAME_SLACK = 1e-6  # m a chunk's frame for its boxes' bounds reaches beyond the chunk's float32 bounds


def _box_bounds(vol: Volumes, t: AABBTree, pf: np.ndarray, pi: np.ndarray, bx: np.ndarray, base: np.ndarray,
                unit: np.ndarray) -> np.ndarray:
    """Fill each tree position's chunk frame (pf[:, 6:9] lo, pf[:, 9:12] step, float32) and return per packed
    box its world bounds (b, 6) uint8 [lo 3, hi 3]: lo + k * step (float64 of the float32s) contains the box
    as the kernel decodes it, rounded outward and one step wider."""
    # The frame is the chunk's bounds widened by FRAME_SLACK: the item bounds come from numpy's decoding, the
    # kernel's may differ in the last bit, and a box touching its chunk's bounds must still fit the frame.
    lo64 = t.item_lo.astype(np.float64) - FRAME_SLACK
    lo32 = lo64.astype(np.float32)
    lo32 = np.where(lo32 > lo64, np.nextafter(lo32, np.float32(-np.inf)), lo32).astype(np.float32)
    ext = (t.item_hi.astype(np.float64) + FRAME_SLACK - lo32) / 254.0
    st32 = ext.astype(np.float32)
    pf[:, 6:9] = lo32
    pf[:, 9:12] = np.where(st32 < ext, np.nextafter(st32, np.float32(np.inf)), st32)
    ba = np.empty((len(bx), 6), np.uint8)
    if _bounds_compiled is not None:
        bad = _bounds_compiled(pf, pi, bx, base, unit, float(vol.centre_unit), ba)
    else:
        bad = _bounds_numpy(vol, t, pf, pi, ba)
    if bad:
        raise ValueError(f"{bad} boxes' bounds do not fit their chunk's")
    return ba


def _bounds_numpy(vol: Volumes, t: AABBTree, pf: np.ndarray, pi: np.ndarray, ba: np.ndarray) -> int:
    """_bounds without numba (numpy decoding, BOUNDS_BATCH boxes at a time)."""
    item = t.order.astype(np.int64)
    K, S = len(vol.chunk_elem), int(vol.samples)
    part, ch = item // K, item % K
    first = part * S + vol.chunk_start[ch]
    n_rows = (pi[:, 5] & 255).astype(np.int64)
    cut = np.searchsorted(np.cumsum(n_rows), np.arange(BOUNDS_BATCH, len(ba) + BOUNDS_BATCH, BOUNDS_BATCH))
    bad = 0
    for p0, p1 in zip(np.concatenate([[0], cut[:-1] + 1]), cut + 1):
        p1 = min(int(p1), len(pi))
        if p0 >= p1:
            continue
        rows, owner = expand_ranges(first[p0:p1], first[p0:p1] + n_rows[p0:p1])
        X = vol.boxes(rows)
        e = np.einsum("nij,nj->ni", np.abs(X[:, 3:12].reshape(-1, 3, 3)), X[:, 12:15])
        lo, st = pf[p0 + owner, 6:9].astype(np.float64), pf[p0 + owner, 9:12].astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            kl = np.clip(np.nan_to_num(np.floor((X[:, :3] - e - lo) / st)) - 1, 0, 255)
            kh = np.clip(np.nan_to_num(np.ceil((X[:, :3] + e - lo) / st)) + 1, 0, 255)
        at = slice(int(pi[p0, 4]), int(pi[p0, 4]) + len(rows))
        ba[at, 0:3], ba[at, 3:6] = kl, kh
        bad += int(np.sum(lo + kl * st > X[:, :3] - e) + np.sum(lo + kh * st < X[:, :3] + e))
    return bad


def _quantised_bounds(t: AABBTree, pre: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Leaf frames (nodes, 6) float64 [lo, step] at pre-order rows and item bounds (items, 6) uint8 such that
    lo + k * step (float64, this very expression) is <= an item's lower bounds and >= its upper ones."""
    leaves = np.flatnonzero(t.children[:, 0] < 0)
    leaves = leaves[np.argsort(t.start[leaves], kind="stable")]
    owner = np.repeat(leaves, t.stop[leaves] - t.start[leaves])  # leaf of each tree position
    if len(owner) != t.size:
        raise ValueError("tree leaves do not cover the items once each")
    lo = t.lo.astype(np.float64)
    # 254 steps over the box, rounded up: 255 of them always reach past its top.
    step = np.nextafter((t.hi.astype(np.float64) - lo) / 254.0, np.inf)
    lq = np.zeros((t.nodes, 6))
    lq[pre, 0:3], lq[pre, 3:6] = lo, step
    nlo, st = lo[owner], step[owner]
    ilo, ihi = t.item_lo.astype(np.float64), t.item_hi.astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        kl = np.clip(np.nan_to_num(np.floor((ilo - nlo) / st)), 0, 255)
        kh = np.clip(np.nan_to_num(np.ceil((ihi - nlo) / st)), 0, 255)
    for _ in range(3):  # float rounding: move a step outward where the decoded bound is inside the item's
        kl = np.where((nlo + kl * st > ilo) & (kl > 0), kl - 1, kl)
        kh = np.where((nlo + kh * st < ihi) & (kh < 255), kh + 1, kh)
    if np.any(nlo + kl * st > ilo) or np.any(nlo + kh * st < ihi):
        raise ValueError("item bounds do not fit their leaf's box")
    return lq, np.concatenate([kl, kh], axis=1).astype(np.uint8)


def preorder(children: np.ndarray) -> np.ndarray:
    """(n,) position of each tree node in depth-first pre-order (a node, its first child's subtree, then its
    second's), from children (n, 2) (-1 at leaves; node 0 the root, children deeper than their parent)."""
    n = len(children)
    levels = by_depth(children)
    size = np.ones(n, np.int64)
    for lv in reversed(levels):
        inner = lv[children[lv, 0] >= 0]
        size[inner] += size[children[inner, 0]] + size[children[inner, 1]]
    pre = np.zeros(n, np.int64)
    for lv in levels:
        inner = lv[children[lv, 0] >= 0]
        pre[children[inner, 0]] = pre[inner] + 1
        pre[children[inner, 1]] = pre[inner] + 1 + size[children[inner, 0]]
    return pre


def blocked_keys(vol: Volumes, box: np.ndarray, mark: np.ndarray, engine: str | None = None,
                 out: np.ndarray | None = None) -> tuple[np.ndarray, int, int]:
    """Sorted keys element * 2 + (1 if held part else 0) of everything with a box meeting `box` (2, 3),
    plus the numbers of candidate chunks and boxes tested.

    `mark` is a bool scratch array of 2 * elements, all False, and left all False; `out`, if given, an
    int64 scratch array of the same length (saves an allocation per call).
    """
    box = np.ascontiguousarray(box, dtype=np.float64)
    engine = engine or ENGINE
    if vol.tree.size == 0:
        return np.zeros(0, np.int64), 0, 0
    if engine == "numba":
        if _blocked_compiled is None:
            raise RuntimeError("the numba engine is not available (numba not installed or SLRS_NUMBA=0)")
        if out is None or len(out) < len(mark):
            out = np.empty(len(mark), np.int64)
        n, items, boxes, _ = _blocked_compiled(*_tree_args(vol), box, mark, out)
        return np.sort(out[:n]), int(items), int(boxes)
    return _blocked_numpy(vol, box, mark)


def move_keys(vol: Volumes, box: np.ndarray | None, old: np.ndarray, count: np.ndarray, invalid: np.ndarray,
              verified: np.ndarray, mark: np.ndarray, out: np.ndarray, engine: str | None = None) -> np.ndarray:
    """An object's whole move: it stops blocking the keys `old` and (unless `box` is None) starts blocking
    what meets `box` (2, 3). Updates the per-key blocker counts `count` (2 * elements, int32) and clears the
    exact-check marks `invalid` / `verified` (modes, elements) the change may invalidate, in place; returns
    the sorted new keys. With the numba engine, one compiled call and no Python per element."""
    engine = engine or ENGINE
    if engine == "numba" and _move_compiled is not None and vol.tree.size:
        place = box is not None
        q = np.ascontiguousarray(box, dtype=np.float64) if place else _NO_BOX
        n, _ = _move_compiled(*_tree_args(vol), q, mark, out, old, count, invalid, verified, place)
        return out[:n].copy()
    if engine == "numba" and _move_compiled is None:
        raise RuntimeError("the numba engine is not available (numba not installed or SLRS_NUMBA=0)")
    _clear_numpy(old, count, -1, invalid, verified, True)
    if box is None:
        return np.zeros(0, np.int64)
    keys, _, _ = blocked_keys(vol, box, mark, "numpy")
    _clear_numpy(keys, count, 1, invalid, verified, False)
    return keys


_NO_BOX = np.zeros((2, 3))


def _clear_numpy(keys: np.ndarray, count: np.ndarray, step: int, invalid: np.ndarray, verified: np.ndarray,
                 release: bool) -> None:
    """The numpy form of _clear (keys are distinct)."""
    count[keys] += step
    arm, held = keys[(keys & 1) == 0] >> 1, keys[(keys & 1) == 1] >> 1
    for marks in (verified, invalid) if release else (verified,):
        marks[:, arm] = False
        marks[1:, held] = False


def _blocked_numpy(vol: Volumes, box: np.ndarray, mark: np.ndarray) -> tuple[np.ndarray, int, int]:
    items = vol.tree.query(box)
    K, S, h = len(vol.chunk_elem), vol.samples, vol.parts - 1
    part, ch = items // K, items % K
    key = vol.chunk_elem[ch].astype(np.int64) * 2 + (part == h)
    start = part.astype(np.int64) * S + vol.chunk_start[ch]
    stop = part.astype(np.int64) * S + vol.chunk_stop[ch]
    mid = (start + stop - 1) // 2
    hit1 = obbs_meet_box(vol.boxes(mid), box)
    mark[key[hit1]] = True
    rest = ~mark[key]
    rows, owner = expand_ranges(start[rest], stop[rest])
    if len(rows):
        keep = rows != mid[rest][owner]
        rows, owner = rows[keep], owner[keep]
    hit2 = obbs_meet_box(vol.boxes(rows), box)
    mark[key[rest][owner[hit2]]] = True
    blocked = np.flatnonzero(mark)
    mark[blocked] = False
    return blocked.astype(np.int64), len(items), int(len(items) + len(rows))
