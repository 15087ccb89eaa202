"""SPITE's update kernel: which (element, arm-or-held) pairs have a swept box that meets an object's box.

Two engines, one geometry: both walk the AABB tree over chunk bounds, decode the
compact boxes of candidate chunks (slrs.geometry.obb.quat_rotation) and run the
separating-axis test of slrs.geometry.obb (world_axes_apart, other_axes_apart).

- compiled (numba, when importable): one loop that descends the tree, skips a
  chunk as soon as its (element, arm/held) is already blocked, and stops testing
  a chunk at its first meeting box. About 10-30 us per update.
- numpy (fallback, or SLRS_NUMBA=0): the tree query, then the middle box of
  every candidate chunk, then the other boxes of chunks still unblocked, as
  whole-array operations. About 1 ms per update.

numba was chosen over a C extension because it ships manylinux/macOS/Windows
wheels for the Pythons and numpy versions we support, so `pip install` needs no
compiler, and the kernel stays Python source that the fallback shares.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np

from slrs.geometry.bvh import expand_ranges
from slrs.geometry.obb import (
    obbs_meet_box,
    other_axes_apart,
    quat_rotation,
    world_axes_apart,
)

if TYPE_CHECKING:
    from slrs.spite.volumes import Volumes

EPS = 1e-6  # widening of the 9 edge-pair axes, as in obbs_meet_box
_world: Any = None  # the compiled geometry, set by _compile (numba resolves them at compile time)
_other: Any = None
_rot: Any = None


def _load_numba():
    if os.environ.get("SLRS_NUMBA", "1").strip().lower() in ("0", "false", "no", "off"):
        return None
    try:
        import numba
    except ImportError:
        return None
    return numba


def _box_meets(origin, offset, cu, quat, extra, base, unit, item, row, part, qc, qh):
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rot(np.float64(quat[row, 0]), np.float64(quat[row, 1]),
                                                        np.float64(quat[row, 2]), np.float64(quat[row, 3]))
    h0 = base[part, 0] + extra[row, 0] * unit[part]
    h1 = base[part, 1] + extra[row, 1] * unit[part]
    h2 = base[part, 2] + extra[row, 2] * unit[part]
    d0 = (np.float64(origin[item, 0]) + offset[row, 0] * cu) - qc[0]
    d1 = (np.float64(origin[item, 1]) + offset[row, 1] * cu) - qc[1]
    d2 = (np.float64(origin[item, 2]) + offset[row, 2] * cu) - qc[2]
    if _world(d0, d1, d2, abs(r00), abs(r01), abs(r02), abs(r10), abs(r11), abs(r12), abs(r20), abs(r21),
             abs(r22), h0, h1, h2, qh[0], qh[1], qh[2]):
        return False
    return not _other(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, h0, h1, h2, qh[0], qh[1], qh[2],
                     EPS)


def _blocked(lo, hi, children, start, stop, order, item_lo, item_hi, chunk_elem, chunk_start, chunk_stop,
            origin, offset, cu, quat, extra, base, unit, K, S, held_part, qlo, qhi, qc, qh, mark, out):
    stack = np.empty(128, np.int64)
    stack[0] = 0
    top = 1
    n_out = 0
    n_items = 0
    n_boxes = 0
    while top > 0:
        top -= 1
        node = stack[top]
        if (lo[node, 0] > qhi[0] or lo[node, 1] > qhi[1] or lo[node, 2] > qhi[2]
                or hi[node, 0] < qlo[0] or hi[node, 1] < qlo[1] or hi[node, 2] < qlo[2]):
            continue
        if children[node, 0] >= 0:
            stack[top] = children[node, 0]
            stack[top + 1] = children[node, 1]
            top += 2
            continue
        for pos in range(start[node], stop[node]):
            if (item_lo[pos, 0] > qhi[0] or item_lo[pos, 1] > qhi[1] or item_lo[pos, 2] > qhi[2]
                    or item_hi[pos, 0] < qlo[0] or item_hi[pos, 1] < qlo[1] or item_hi[pos, 2] < qlo[2]):
                continue
            n_items += 1
            item = order[pos]
            part = item // K
            ch = item - part * K
            key = chunk_elem[ch] * 2 + (1 if part == held_part else 0)
            if mark[key]:
                continue
            r0 = part * S + chunk_start[ch]
            r1 = part * S + chunk_stop[ch]
            mid = (r0 + r1 - 1) // 2
            n_boxes += 1
            hit = _box_meets(origin, offset, cu, quat, extra, base, unit, item, mid, part, qc, qh)
            row = r0
            while not hit and row < r1:
                if row != mid:
                    n_boxes += 1
                    hit = _box_meets(origin, offset, cu, quat, extra, base, unit, item, row, part, qc, qh)
                row += 1
            if hit:
                mark[key] = True
                out[n_out] = key
                n_out += 1
    for i in range(n_out):
        mark[out[i]] = False
    return n_out, n_items, n_boxes

def _voxel_keys(X, lo, hi, origin, h, dims, elem, stride, out):
    """cell * stride + element for every (box, cell) pair whose cell the box meets (the DRM build)."""
    n = 0
    for b in range(len(X)):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = X[b, 3], X[b, 4], X[b, 5], X[b, 6], X[b, 7], X[b, 8], \
            X[b, 9], X[b, 10], X[b, 11]
        a00, a01, a02, a10, a11, a12, a20, a21, a22 = abs(r00), abs(r01), abs(r02), abs(r10), abs(r11), \
            abs(r12), abs(r20), abs(r21), abs(r22)
        for i in range(lo[b, 0], hi[b, 0] + 1):
            d0 = X[b, 0] - ((origin[0] + i * h) + (origin[0] + i * h + h)) / 2.0
            for j in range(lo[b, 1], hi[b, 1] + 1):
                d1 = X[b, 1] - ((origin[1] + j * h) + (origin[1] + j * h + h)) / 2.0
                for k in range(lo[b, 2], hi[b, 2] + 1):
                    d2 = X[b, 2] - ((origin[2] + k * h) + (origin[2] + k * h + h)) / 2.0
                    b0 = ((origin[0] + i * h + h) - (origin[0] + i * h)) / 2.0
                    b1 = ((origin[1] + j * h + h) - (origin[1] + j * h)) / 2.0
                    b2 = ((origin[2] + k * h + h) - (origin[2] + k * h)) / 2.0
                    if _world(d0, d1, d2, a00, a01, a02, a10, a11, a12, a20, a21, a22, X[b, 12], X[b, 13],
                             X[b, 14], b0, b1, b2):
                        continue
                    if _other(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, X[b, 12], X[b, 13],
                             X[b, 14], b0, b1, b2, EPS):
                        continue
                    out[n] = ((i * dims[1] + j) * dims[2] + k) * stride + elem[b]
                    n += 1
    return n


# The compiled engine. These are plain Python functions (never called uncompiled); numba compiles
# them at first use and caches the machine code on disk. The cache is named after the source of the
# geometry they inline from slrs.geometry.obb, because numba only notices edits to this file.


def _compile(numba):
    """Compile the kernels (cached across processes); module-level functions, so numba can cache them."""
    import hashlib
    import inspect

    g = globals()
    tag = hashlib.sha256("".join(inspect.getsource(f) for f in (world_axes_apart, other_axes_apart, quat_rotation))
                         .encode()).hexdigest()[:10]
    g["_world"] = numba.njit(inline="always")(world_axes_apart)
    g["_other"] = numba.njit(inline="always")(other_axes_apart)
    g["_rot"] = numba.njit(inline="always")(quat_rotation)
    g["_box_meets"] = numba.njit(inline="always")(_box_meets)
    out = []
    for f in (_blocked, _voxel_keys):
        f.__qualname__ = f"{f.__name__}_{tag}"
        out.append(numba.njit(cache=True, nogil=True)(f))
    return tuple(out)


_numba = _load_numba()
_blocked_compiled, _voxel_compiled = _compile(_numba) if _numba is not None else (None, None)
ENGINE = "numba" if _blocked_compiled is not None else "numpy"


def voxel_keys(X: np.ndarray, lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, h: float, dims: np.ndarray,
               elem: np.ndarray, stride: int) -> np.ndarray:
    """Compiled DRM voxelisation of decoded boxes X (n, 15) over their cell ranges lo..hi (n, 3), inclusive:
    cell * stride + elem for each cell a box meets (cells as origin + ijk * h .. + h, as the numpy path)."""
    if _voxel_compiled is None:
        raise RuntimeError("the numba engine is not available (numba not installed or SLRS_NUMBA=0)")
    cap = int(((hi - lo + 1).prod(axis=1)).sum())
    out = np.empty(cap, np.int64)
    n = _voxel_compiled(np.ascontiguousarray(X), lo.astype(np.int64), hi.astype(np.int64), origin.astype(np.float64),
                        float(h), dims.astype(np.int64), elem.astype(np.int64), int(stride), out)
    return out[:n]


def _query_box(box: np.ndarray, dt: type) -> tuple[np.ndarray, np.ndarray]:
    """The query box rounded outwards to the tree's float type (never narrower than the float64 box)."""
    lo = box[0].astype(dt)
    hi = box[1].astype(dt)
    lo = np.where(lo.astype(np.float64) > box[0], np.nextafter(lo, dt(-np.inf)), lo)
    hi = np.where(hi.astype(np.float64) < box[1], np.nextafter(hi, dt(np.inf)), hi)
    return lo, hi


def blocked_keys(vol: Volumes, box: np.ndarray, mark: np.ndarray, engine: str | None = None,
                 out: np.ndarray | None = None) -> tuple[np.ndarray, int, int]:
    """Sorted keys element * 2 + (1 if held part else 0) of everything with a box meeting `box` (2, 3),
    plus the numbers of candidate chunks and boxes tested.

    `mark` is a bool scratch array of 2 * elements, all False, and left all False; `out`, if given, an
    int64 scratch array of the same length (saves an allocation per call).
    """
    box = np.asarray(box, dtype=np.float64)
    engine = engine or ENGINE
    if vol.tree.size == 0:
        return np.zeros(0, np.int64), 0, 0
    if engine == "numba":
        if _blocked_compiled is None:
            raise RuntimeError("the numba engine is not available (numba not installed or SLRS_NUMBA=0)")
        t = vol.tree
        qlo, qhi = _query_box(box, t.lo.dtype.type)
        if out is None or len(out) < len(mark):
            out = np.empty(len(mark), np.int64)
        n, items, boxes = _blocked_compiled(
            t.lo, t.hi, t.children, t.start, t.stop, t.order, t.item_lo, t.item_hi, vol.chunk_elem,
            vol.chunk_start, vol.chunk_stop, vol.origin, vol.offset, vol.centre_unit, vol.quat, vol.extra, vol.base,
            vol.unit, len(vol.chunk_elem),
            vol.samples, vol.parts - 1, qlo, qhi, (box[0] + box[1]) / 2.0, (box[1] - box[0]) / 2.0, mark, out)
        return np.sort(out[:n]), int(items), int(boxes)
    return _blocked_numpy(vol, box, mark)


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
