"""The AABB tree must return exactly the boxes a brute-force scan finds, whatever the data."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from slrs.geometry.bvh import brute_force_query, build_tree, expand_ranges


def _boxes(rng: np.random.Generator, n: int, spread: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    c = rng.uniform(0, spread, (n, 3))
    h = rng.exponential(0.03, (n, 3))
    return c - h, c + h


def _assert_exact_up_to_storage_rounding(got: np.ndarray, lo: np.ndarray, hi: np.ndarray, box: np.ndarray) -> None:
    """Every truly overlapping box is found; an extra one may only be a box within float32 rounding of touching
    (the tree stores rounded-outwards float32, so it is conservative, never exact by luck)."""
    got = np.sort(got)
    assert np.isin(brute_force_query(lo, hi, box), got).all()
    eps = 4 * np.finfo(np.float32).eps * max(1.0, float(np.abs(box).max()))
    assert np.isin(got, brute_force_query(lo, hi, box + np.array([[-eps], [eps]]))).all()
    assert len(np.unique(got)) == len(got)


@settings(max_examples=60, deadline=None)
@given(n=st.integers(0, 3000), leaf=st.sampled_from([1, 2, 8, 16]), seed=st.integers(0, 2**31 - 1),
       dup=st.booleans())
def test_query_matches_brute_force(n, leaf, seed, dup):
    rng = np.random.default_rng(seed)
    lo, hi = _boxes(rng, n)
    if dup and n:
        lo[n // 2:], hi[n // 2:] = lo[0], hi[0]  # many identical boxes: splits on equal keys
    tree = build_tree(lo, hi, leaf_size=leaf)
    for _ in range(5):
        c = rng.uniform(-0.1, 1.1, 3)
        h = rng.uniform(0, 0.2, 3)
        box = np.stack([c - h, c + h])
        q, items = tree.query_many(np.stack([box, box + 0.05]))
        for got, b in ((np.sort(tree.query(box)), box), (items[q == 0], box), (items[q == 1], box + 0.05)):
            _assert_exact_up_to_storage_rounding(got, lo, hi, b)


def test_touching_boxes_count_and_float32_storage_never_loses_one():
    # Boxes whose faces sit exactly on the query's faces, at values float32 cannot represent.
    x = 0.1 + np.arange(50) * 1e-9
    lo = np.stack([x - 0.05, np.zeros(50), np.zeros(50)], 1)
    hi = np.stack([x, np.ones(50), np.ones(50)], 1)
    tree = build_tree(lo, hi, leaf_size=4)
    for xi in x:
        box = np.array([[xi, 0.5, 0.5], [xi + 0.01, 0.6, 0.6]])
        want = brute_force_query(lo, hi, box)
        got = np.sort(tree.query(box))
        assert set(want) <= set(got)
        # The only extras allowed are boxes within float32 rounding of touching.
        extra = np.setdiff1d(got, want)
        assert np.all(xi - hi[extra, 0] < 1e-6)


def test_tree_is_balanced_and_leaves_partition_the_items():
    rng = np.random.default_rng(1)
    lo, hi = _boxes(rng, 10_000)
    tree = build_tree(lo, hi, leaf_size=8)
    leaves = tree.children[:, 0] < 0
    sizes = tree.stop[leaves] - tree.start[leaves]
    assert sizes.max() <= 8 and sizes.min() >= 1
    assert np.array_equal(np.sort(tree.order), np.arange(10_000))
    pos, _ = expand_ranges(tree.start[leaves], tree.stop[leaves])
    assert np.array_equal(np.sort(pos), np.arange(10_000))
    # Every node box contains its items.
    owner = np.repeat(np.nonzero(leaves)[0], sizes)
    pos, _ = expand_ranges(tree.start[leaves], tree.stop[leaves])
    assert np.all(tree.lo[owner] <= tree.item_lo[pos]) and np.all(tree.hi[owner] >= tree.item_hi[pos])
    # Median splits: depth about log2(n / leaf).
    depth, frontier = 0, np.array([0])
    while len(frontier):
        ch = tree.children[frontier]
        frontier = ch[ch[:, 0] >= 0].ravel()
        depth += 1
    assert depth <= int(np.ceil(np.log2(10_000 / 8))) + 2


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match=r"must both be \(n, 3\)"):
        build_tree(np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="leaf_size"):
        build_tree(np.zeros((3, 3)), np.ones((3, 3)), leaf_size=0)
