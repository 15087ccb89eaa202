"""An array-based AABB tree (bounding volume hierarchy) in numpy.

SPITE stores hundreds of thousands to millions of swept-volume boxes and asks,
for every object move, which of them meet one small box. A Python loop per
tree node would cost more than scanning all boxes, so both the build and the
query work on whole tree levels at once:

- build: top-down median split on the longest axis of the item centres, one
  `lexsort` per level for every node of that level together;
- query: a frontier of (query, node) pairs, advanced one level per step with
  vectorised box tests, so a query costs ~depth numpy calls however many
  nodes it visits.

Leaves hold up to `leaf_size` consecutive items of the permuted order, which
keeps a leaf's items contiguous so their boxes are one slice.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass
class AABBTree:
    """Node boxes (K, 2, 3), children (K, 2) (-1 for leaves) and leaf item ranges into `order`."""

    lo: np.ndarray  # (K, 3) node box minima
    hi: np.ndarray  # (K, 3) node box maxima
    children: np.ndarray  # (K, 2) int32, -1 at leaves
    start: np.ndarray  # (K,) int64 first position in `order` of the node's items
    stop: np.ndarray  # (K,) int64 one past the last position
    order: np.ndarray  # (n,) int32 (int64 beyond 2**31 items) item ids in tree order
    item_lo: np.ndarray  # (n, 3) item box minima, in tree order
    item_hi: np.ndarray  # (n, 3) item box maxima, in tree order

    @property
    def size(self) -> int:
        return len(self.order)

    @property
    def nodes(self) -> int:
        return len(self.start)

    def arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}{k}": getattr(self, k)
                for k in ("lo", "hi", "children", "start", "stop", "order", "item_lo", "item_hi")}

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray], prefix: str) -> AABBTree:
        keys = ("lo", "hi", "children", "start", "stop", "order", "item_lo", "item_hi")
        return cls(*(d[f"{prefix}{k}"] for k in keys))

    def query(self, box: np.ndarray) -> np.ndarray:
        """Ids of the items whose box overlaps `box` (2, 3) (touching counts), unsorted.

        One box only, so each level is a gather and one comparison of (nodes, 6) arrays:
        a node box [lo, -hi] overlaps when it is <= [query hi, -query lo] componentwise.
        """
        if self.size == 0:
            return np.zeros(0, np.int64)
        box = np.asarray(box, dtype=np.float64)
        dt = self.lo.dtype.type
        # One ulp outwards after the cast: never narrower than the float64 box.
        q6 = np.nextafter(np.concatenate([box[1], -box[0]]).astype(dt), dt(np.inf))
        b6, wide, is_leaf = self._box6, self._wide, self._is_leaf
        fn = np.zeros(1, dtype=np.int32)
        leaves = []
        while len(fn):
            fn = fn[(b6[fn] <= q6).all(axis=1)]
            leaf = is_leaf[fn]
            leaves.append(fn[leaf])
            ch = wide[fn[~leaf]].ravel()
            fn = ch[ch >= 0]
        ln = np.concatenate(leaves)
        pos, _ = expand_ranges(self.start[ln], self.stop[ln])
        pos = pos[(np.take(self._item6, pos, axis=0) <= q6).all(axis=1)]
        return self.order[pos]

    @cached_property
    def _is_leaf(self) -> np.ndarray:
        return self.children[:, 0] < 0

    @cached_property
    def _wide(self) -> np.ndarray:
        """(K, 8) descendants three binary levels down (a leaf on the way stands for itself; -1 pads):
        the query descends three levels per numpy round."""
        ch, leaf = self.children, self._is_leaf
        cur = np.where(leaf[:, None], -1, ch)
        for _ in range(2):
            c = np.maximum(cur, 0)
            stop = (cur < 0) | leaf[c]
            nxt = np.stack([np.where(stop, cur, ch[c, 0]), np.where(stop, -1, ch[c, 1])], axis=2)
            cur = nxt.reshape(len(ch), -1)
        return np.ascontiguousarray(cur, dtype=np.int32)

    @cached_property
    def _box6(self) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate([self.lo, -self.hi], axis=1))

    @cached_property
    def _item6(self) -> np.ndarray:
        return np.ascontiguousarray(np.concatenate([self.item_lo, -self.item_hi], axis=1))

    def query_many(self, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All (query, item) overlapping pairs for query boxes (Q, 2, 3): (query ids, item ids)."""
        boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 2, 3)
        if self.size == 0 or len(boxes) == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        qlo = _round(boxes[:, 0], self.lo.dtype.type, down=True)
        qhi = _round(boxes[:, 1], self.lo.dtype.type, down=False)
        fq = np.arange(len(boxes))
        fn = np.zeros(len(boxes), dtype=np.int64)
        leaf_q, leaf_n = [], []
        while len(fn):
            hit = np.all((self.lo[fn] <= qhi[fq]) & (self.hi[fn] >= qlo[fq]), axis=1)
            fq, fn = fq[hit], fn[hit]
            ch = self.children[fn]
            leaf = ch[:, 0] < 0
            leaf_q.append(fq[leaf])
            leaf_n.append(fn[leaf])
            inner = ~leaf
            fq = np.repeat(fq[inner], 2)
            fn = ch[inner].ravel().astype(np.int64)
        lq, ln = np.concatenate(leaf_q), np.concatenate(leaf_n)
        pos, owner = expand_ranges(self.start[ln], self.stop[ln])
        q = lq[owner]
        ok = np.all((self.item_lo[pos] <= qhi[q]) & (self.item_hi[pos] >= qlo[q]), axis=1)
        q, item = q[ok], self.order[pos[ok]]
        key = np.lexsort((item, q))
        return q[key], item[key]


def expand_ranges(start: np.ndarray, stop: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Concatenated aranges [start_i, stop_i) and the range each position came from."""
    lens = (stop - start).astype(np.int64)
    total = int(lens.sum())
    if total == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    owner = np.repeat(np.arange(len(lens)), lens)
    offsets = np.cumsum(lens) - lens
    pos = np.arange(total, dtype=np.int64) - np.repeat(offsets, lens) + np.repeat(start.astype(np.int64), lens)
    return pos, owner



def build_tree(lo: np.ndarray, hi: np.ndarray, leaf_size: int = 8, dtype: type = np.float32) -> AABBTree:
    """Build a tree over item boxes lo, hi (n, 3) by median splits on the longest centre axis.

    Boxes are rounded outwards when stored as float32, so the tree never misses
    an overlap that the float64 boxes have.
    """
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    n = len(lo)
    if lo.shape != hi.shape or lo.ndim != 2 or lo.shape[1] != 3:
        raise ValueError(f"build_tree: lo and hi must both be (n, 3), got {lo.shape} and {hi.shape}")
    if leaf_size < 1:
        raise ValueError(f"build_tree: leaf_size must be >= 1, got {leaf_size}")
    centre = (lo + hi) / 2.0
    perm = np.arange(n, dtype=np.int64)
    # Nodes are created level by level; each level's segments partition [0, n) in `perm` order.
    starts, stops, parents, sides = [np.array([0])], [np.array([n])], [np.array([-1])], [np.array([0])]
    level_start, level_stop = np.array([0]), np.array([n])
    level_ids = np.array([0])
    next_id = 1
    while n and len(level_start):
        size = level_stop - level_start
        split = size > leaf_size
        if not split.any():
            break
        s0, s1, ids = level_start[split], level_stop[split], level_ids[split]
        pos, seg = expand_ranges(s0, s1)
        items = perm[pos]
        c = centre[items]
        offsets = np.cumsum(s1 - s0) - (s1 - s0)
        cmin = np.minimum.reduceat(c, offsets, axis=0)
        cmax = np.maximum.reduceat(c, offsets, axis=0)
        axis = np.argmax(cmax - cmin, axis=1)
        key = c[np.arange(len(items)), axis[seg]]
        perm[pos] = items[np.lexsort((key, seg))]
        mid = (s0 + s1) // 2
        k = len(s0)
        left = np.arange(next_id, next_id + k)
        right = left + k
        next_id += 2 * k
        starts += [s0, mid]
        stops += [mid, s1]
        parents += [ids, ids]
        sides += [np.zeros(k, int), np.ones(k, int)]
        level_start = np.concatenate([s0, mid])
        level_stop = np.concatenate([mid, s1])
        level_ids = np.concatenate([left, right])
    start = np.concatenate(starts).astype(np.int64)
    stop = np.concatenate(stops).astype(np.int64)
    parent = np.concatenate(parents)
    side = np.concatenate(sides)
    K = len(start)
    children = np.full((K, 2), -1, dtype=np.int32)
    children[parent[1:], side[1:]] = np.arange(1, K, dtype=np.int32)
    ilo = _round(lo[perm], dtype, down=True)
    ihi = _round(hi[perm], dtype, down=False)
    nlo: np.ndarray = np.empty((K, 3), dtype)
    nhi: np.ndarray = np.empty((K, 3), dtype)
    if n:
        # Leaves partition [0, n); in start order, reduceat's segments are exactly their ranges.
        leaves = np.nonzero(children[:, 0] < 0)[0]
        leaves = leaves[np.argsort(start[leaves])]
        nlo[leaves] = np.minimum.reduceat(ilo, start[leaves], axis=0)
        nhi[leaves] = np.maximum.reduceat(ihi, start[leaves], axis=0)
    for level in by_depth(children)[::-1]:
        lv = level[children[level, 0] >= 0]
        a, b = children[lv, 0], children[lv, 1]
        nlo[lv] = np.minimum(nlo[a], nlo[b])
        nhi[lv] = np.maximum(nhi[a], nhi[b])
    if n == 0:
        nlo[:] = np.inf
        nhi[:] = -np.inf
    order = perm.astype(np.int32) if n < 2**31 else perm
    return AABBTree(nlo, nhi, children, start, stop, order, ilo, ihi)


def by_depth(children: np.ndarray) -> list[np.ndarray]:
    """Node ids grouped by depth, root first."""
    out = [np.array([0])]
    while True:
        cur = out[-1]
        ch = children[cur]
        ch = ch[ch[:, 0] >= 0].ravel()
        if len(ch) == 0:
            return out
        out.append(ch)


def _round(x: np.ndarray, dtype: type, down: bool) -> np.ndarray:
    """Cast to `dtype`, moving each value one step outwards if the cast moved it inwards."""
    y: np.ndarray = x.astype(dtype)
    if np.dtype(dtype) == np.float64:
        return y
    if down:
        bad = y.astype(np.float64) > x
        y[bad] = np.nextafter(y[bad], dtype(-np.inf))
    else:
        bad = y.astype(np.float64) < x
        y[bad] = np.nextafter(y[bad], dtype(np.inf))
    return y


def brute_force_query(lo: np.ndarray, hi: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Reference: ids of all boxes overlapping `box`, by testing every one."""
    return np.nonzero(np.all((lo <= box[1]) & (hi >= box[0]), axis=1))[0]
