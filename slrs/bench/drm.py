"""The DRM baseline (Leven & Hutchinson 2002): a voxel map from workspace cells to roadmap elements.

Every cell of a regular grid lists the edges and nodes whose swept volume
occupies it; an object move voxelises the object's box and blocks everything
listed in the cells it touches. We voxelise exactly the same inflated
per-sample boxes SPITE builds (slrs.spite.volumes.Volumes), so both are equally
conservative and the comparison isolates the data structure: a grid lookup
against SPITE's tree query plus exact box test. A cell is occupied when a
separating-axis test says the box meets it, so the map is sound; its price is
that an object blocks whatever shares a cell with it, hence more false unknowns
as cells grow, and a build cost that grows with the cube of 1/cell size.

Objects can only stand inside the shelf, so the grid covers the shelf's bounds
(plus a margin) rather than the whole reach of the arm: a choice in DRM's favour.

With numba (as SPITE's kernel, slrs.spite.kernel), the voxelisation runs compiled, with the kernel's
separating-axis test (`kernel.apart`) inlined; the numpy path gives the same cells.

A planner that keeps a safety margin from every object (ws.motion) needs the map to
keep it too: `Drm(..., margin=m)` voxelises every object's box grown by m, as SPITE
queries its tree with the grown box; without it the map is unsound for that planner.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from slrs.core.errors import SlrsError
from slrs.core.progress import ProgressFn, no_progress
from slrs.geometry.bvh import expand_ranges
from slrs.geometry.obb import obbs_meet_box
from slrs.geometry.shapes import Placed, Shape, as_pose
from slrs.spite import kernel
from slrs.spite.volumes import Volumes


class DrmError(SlrsError):
    """Bad input to the voxel map (bad cell size, unknown or duplicate object, centre outside the grid)."""


PAIR_BATCH = 2_000_000  # (box, cell) pairs tested per batch while building


def _voxel_keys(X, lo, hi, origin, h, dims, elem, stride, out):
    """cell * stride + element for every (box, cell) pair whose cell the box meets (the DRM build)."""
    n = 0
    for b in range(len(X)):
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = X[b, 3], X[b, 4], X[b, 5], X[b, 6], X[b, 7], X[b, 8], \
            X[b, 9], X[b, 10], X[b, 11]
        for i in range(lo[b, 0], hi[b, 0] + 1):
            d0 = X[b, 0] - ((origin[0] + i * h) + (origin[0] + i * h + h)) / 2.0
            for j in range(lo[b, 1], hi[b, 1] + 1):
                d1 = X[b, 1] - ((origin[1] + j * h) + (origin[1] + j * h + h)) / 2.0
                for k in range(lo[b, 2], hi[b, 2] + 1):
                    d2 = X[b, 2] - ((origin[2] + k * h) + (origin[2] + k * h + h)) / 2.0
                    b0 = ((origin[0] + i * h + h) - (origin[0] + i * h)) / 2.0
                    b1 = ((origin[1] + j * h + h) - (origin[1] + j * h)) / 2.0
                    b2 = ((origin[2] + k * h + h) - (origin[2] + k * h)) / 2.0
                    if _apart_c(d0, d1, d2, r00, r01, r02, r10, r11, r12, r20, r21, r22, X[b, 12], X[b, 13],
                                X[b, 14], b0, b1, b2):
                        continue
                    out[n] = ((i * dims[1] + j) * dims[2] + k) * stride + elem[b]
                    n += 1
    return n


_apart_c: Any = None  # kernel.apart compiled, set by _compile (numba resolves it when compiling _voxel_keys)


def _compile(numba: Any) -> Any:
    """Compile _voxel_keys (cached on disk across processes). Its cache is named after the source of the test
    it inlines from slrs.spite.kernel, because numba only notices edits to this file."""
    global _apart_c
    _apart_c = numba.njit(inline="always")(kernel.apart)
    _voxel_keys.__qualname__ = f"_voxel_keys_{kernel.compiled_tag(kernel.apart)}"
    return numba.njit(cache=True, nogil=True)(_voxel_keys)


_numba = kernel.load_numba()
_voxel_compiled: Any = _compile(_numba) if _numba is not None else None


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


@dataclass
class VoxelMap:
    """Cells of size `h` from `origin`, `dims` per axis; cell c lists elements elems[start[c]:start[c+1]]."""

    origin: np.ndarray
    h: float
    dims: np.ndarray
    start: np.ndarray  # (cells + 1,) int64
    elems: np.ndarray  # (nnz,) int32: edge e, or E + node n
    build_s: float

    @property
    def cells(self) -> int:
        return int(np.prod(self.dims))

    def cell_range(self, box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inclusive integer cell bounds (2, 3) of the cells an axis-aligned box (2, 3) touches, clipped."""
        lo = np.floor((box[0] - self.origin) / self.h).astype(int)
        hi = np.floor((box[1] - self.origin) / self.h).astype(int)
        return np.clip(lo, 0, self.dims - 1), np.clip(hi, 0, self.dims - 1)

    def elements_in(self, box: np.ndarray) -> np.ndarray:
        """Elements listed in any cell the box touches (unique, sorted)."""
        lo, hi = self.cell_range(box)
        ix = [np.arange(lo[a], hi[a] + 1) for a in range(3)]
        cells = ((ix[0][:, None, None] * self.dims[1] + ix[1][None, :, None]) * self.dims[2]
                 + ix[2][None, None, :]).ravel()
        pos, _ = expand_ranges(self.start[cells], self.start[cells + 1])
        return np.unique(self.elems[pos])


def build_voxel_map(vol: Volumes, region: np.ndarray, h: float, progress: ProgressFn = no_progress) -> VoxelMap:
    """Voxelise the arm boxes of `vol` (not the held object's) over `region` (2, 3) at cell size h."""
    if not (np.isfinite(h) and h > 0):
        raise DrmError(f"voxel size must be a positive number of metres, got {h!r}")
    t0 = time.perf_counter()
    region = np.asarray(region, dtype=float)
    dims = np.maximum(1, np.ceil((region[1] - region[0]) / h - 1e-9).astype(int))
    origin = region[0]
    S, P = vol.samples, vol.parts
    sample_elem = np.repeat(vol.chunk_elem, vol.chunk_stop - vol.chunk_start)  # element of each sample
    n_arm = (P - 1) * S
    lo = np.empty((n_arm, 3), np.int64)
    hi = np.empty((n_arm, 3), np.int64)
    for a in range(0, n_arm, PAIR_BATCH):  # decode in slices: the decoded float64 boxes are 120 B each
        X = vol.boxes(slice(a, min(a + PAIR_BATCH, n_arm)))
        ext = np.einsum("nij,nj->ni", np.abs(X[:, 3:12].reshape(-1, 3, 3)), X[:, 12:15])
        lo[a:a + len(X)] = np.floor((X[:, :3] - ext - origin) / h)
        hi[a:a + len(X)] = np.floor((X[:, :3] + ext - origin) / h)
    inside = np.all((hi >= 0) & (lo < dims), axis=1)
    box_ids = np.nonzero(inside)[0]
    lo, hi = np.clip(lo[inside], 0, dims - 1), np.clip(hi[inside], 0, dims - 1)
    span = hi - lo + 1
    n_cells = span.prod(axis=1)
    pairs_cell, pairs_elem = [], []
    # Batches of boxes whose candidate cells add up to about PAIR_BATCH.
    cuts = np.searchsorted(np.cumsum(n_cells), np.arange(PAIR_BATCH, n_cells.sum() + PAIR_BATCH, PAIR_BATCH)) + 1
    bounds = np.unique(np.clip(np.concatenate([[0], cuts, [len(box_ids)]]), 0, len(box_ids)))
    stride = len(vol.held_static) + 1
    for a, b in zip(bounds[:-1], bounds[1:]):
        sl = slice(a, b)
        if kernel.ENGINE == "numba":
            key = np.unique(voxel_keys(vol.boxes(box_ids[sl]), lo[sl], hi[sl], origin, h, dims,
                                       sample_elem[box_ids[sl] % S], stride))
            pairs_cell.append(key // stride)
            pairs_elem.append(key % stride)
            progress(f"drm {h * 100:g} cm: voxelise", int(b), len(box_ids))
            continue
        k, owner = expand_ranges(np.zeros(b - a, np.int64), n_cells[sl])
        sp = span[sl][owner]
        off = np.stack([k // (sp[:, 1] * sp[:, 2]), (k // sp[:, 2]) % sp[:, 1], k % sp[:, 2]], axis=1)
        ijk = lo[sl][owner] + off
        ids = box_ids[sl][owner]
        cell_lo = origin + ijk * h
        uniq, inv = np.unique(ids, return_inverse=True)
        hit = obbs_meet_box(vol.boxes(uniq)[inv], np.stack([cell_lo, cell_lo + h], axis=1))
        cell = (ijk[hit, 0] * dims[1] + ijk[hit, 1]) * dims[2] + ijk[hit, 2]
        key = np.unique(cell * (len(vol.held_static) + 1) + sample_elem[ids[hit] % S])
        pairs_cell.append(key // (len(vol.held_static) + 1))
        pairs_elem.append(key % (len(vol.held_static) + 1))
        progress(f"drm {h * 100:g} cm: voxelise", int(b), len(box_ids))
    cell = np.concatenate(pairs_cell) if pairs_cell else np.zeros(0, np.int64)
    elem = np.concatenate(pairs_elem) if pairs_elem else np.zeros(0, np.int64)
    order = np.lexsort((elem, cell))
    cell, elem = cell[order], elem[order]
    keep = np.ones(len(cell), bool)
    keep[1:] = (cell[1:] != cell[:-1]) | (elem[1:] != elem[:-1])
    cell, elem = cell[keep], elem[keep]
    start = np.searchsorted(cell, np.arange(int(dims.prod()) + 1)).astype(np.int64)
    return VoxelMap(origin, float(h), dims, start, elem.astype(np.int32), time.perf_counter() - t0)


class Drm:
    """Dynamic roadmap labels from a voxel map: the same object interface as slrs.spite.labels.Spite (empty arm only).

    An object is voxelised by its shape's bounding box at its pose, grown by `margin` metres on
    every side (the planner's safety margin: an element outside every grown box keeps the margin);
    `shape` is the default for objects given by a centre or pose alone.
    """

    def __init__(self, vmap: VoxelMap, n_edges: int, n_nodes: int, shape: Shape, margin: float = 0.0) -> None:
        if not (np.isfinite(margin) and margin >= 0):
            raise DrmError(f"margin must be a finite distance >= 0 metres, got {margin!r}")
        self.vmap = vmap
        self.margin = float(margin)
        self.E, self.N = n_edges, n_nodes
        self._shape = shape
        self._count = np.zeros(n_edges + n_nodes, np.int32)
        self._blocked: dict[str, np.ndarray] = {}
        self._objects: dict[str, Placed] = {}

    def _centre(self, name: str, centre: np.ndarray | Placed, shape: Shape | None = None) -> Placed:
        if isinstance(centre, Placed):
            shape, centre = centre.shape, centre.pose
        c = np.asarray(centre, dtype=float)
        if c.shape not in ((3,), (4, 4)) or not np.all(np.isfinite(c)):
            raise DrmError(f"object {name!r}: centre must be 3 finite numbers (or a 4x4 pose), got {centre!r}")
        obj = Placed(shape or self._shape, as_pose(c), name)
        box = self._box(obj)
        top = self.vmap.origin + self.vmap.dims * self.vmap.h
        if np.any(box[0] < self.vmap.origin) or np.any(box[1] > top):
            raise DrmError(f"object {name!r}: centre {np.round(obj.pose[:3, 3], 3).tolist()} is outside the voxel grid "
                           f"{np.round([self.vmap.origin, top], 3).tolist()}")
        return obj

    def add(self, name: str, centre: np.ndarray | Placed, shape: Shape | None = None) -> None:
        if name in self._objects:
            raise DrmError(f"object {name!r} already exists; use update() to move it")
        c = self._centre(name, centre, shape)
        self._place(name, c)

    def update(self, name: str, centre: np.ndarray | Placed, shape: Shape | None = None) -> None:
        if name not in self._objects:
            raise DrmError(f"no object named {name!r}")
        c = self._centre(name, centre, shape or self._objects[name].shape)
        self._count[self._blocked.pop(name)] -= 1
        self._place(name, c)

    def remove(self, name: str) -> None:
        if name not in self._objects:
            raise DrmError(f"no object named {name!r}")
        self._count[self._blocked.pop(name)] -= 1
        del self._objects[name]

    def _box(self, c: Placed) -> np.ndarray:
        """The axis-aligned box (2, 3) an object is voxelised by: its bounds at its pose, grown by the margin."""
        return c.aabb() + np.array([[-self.margin], [self.margin]])

    def _place(self, name: str, c: Placed) -> None:
        blk = self.vmap.elements_in(self._box(c))
        self._count[blk] += 1
        self._blocked[name] = blk
        self._objects[name] = c

    def edge_blocked(self) -> np.ndarray:
        """(E,) bool: edges listed in a cell some object touches (DRM's 'unknown')."""
        return self._count[: self.E] > 0
