"""The DRM baseline must be as sound as SPITE (it voxelises the same boxes) and only coarser."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from slrs.bench.drm import Drm, DrmError, build_voxel_map
from slrs.geometry.bvh import build_tree
from slrs.geometry.obb import encode_obbs
from slrs.spite.volumes import Volumes


def _region(ws, pad=0.03):
    boxes = np.stack([ws.scene.cylinder.aabb_at(c) for c in ws.scene.object_centres()])
    return np.stack([boxes[:, 0].min(0) - pad, boxes[:, 1].max(0) + pad])


@pytest.mark.slow
def test_drm_blocks_everything_spite_blocks(ws, spite):
    vm = build_voxel_map(spite.vol, _region(ws), 0.04)
    rng = np.random.default_rng(0)
    base = ws.scene.object_centres()
    more = 0
    for _ in range(30):
        c = base[rng.integers(len(base))] + [*rng.uniform(-0.02, 0.02, 2), 0.0]
        box = ws.scene.cylinder.aabb_at(c)
        exact = spite.blocked_by_box(box).arm
        drm = vm.elements_in(box)
        assert np.all(np.isin(exact, drm)), "DRM missed an element SPITE's exact test blocks"
        more += len(drm) - len(exact)
    assert more > 0  # the voxels are coarser, so DRM blocks strictly more somewhere


def test_voxelisation_marks_exactly_the_cells_a_box_meets():
    """One tilted box, one element: the occupied cells are those fcl says the box touches."""
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", [0.3, -0.5, 0.9]).as_matrix()
    c, h = np.array([0.13, 0.07, 0.11]), np.array([0.06, 0.02, 0.03])
    o = np.stack([c, c]).astype(np.float32)
    off, q, extra = encode_obbs(np.stack([c, c]), np.stack([R, R]), np.stack([h, h]), h, 1e-6, o, 2e-5)
    lo = c - 0.1
    tree = build_tree(np.array([lo, lo]), np.array([lo + 0.2, lo + 0.2]))
    # Two parts (arm, held) x one sample of one element (a node): the held row is ignored.
    vol = Volumes(o, off, q, extra, np.stack([h, h]), np.full(2, 1e-6), np.array([0]), np.array([1]), np.array([0]),
                  np.zeros(1, np.int8), tree, 1, 2)
    step = 0.02
    vm = build_voxel_map(vol, np.array([[0.0, 0.0, 0.0], [0.26, 0.2, 0.22]]), step)
    box = fcl.CollisionObject(fcl.Box(*(2 * h)))
    box.setTransform(fcl.Transform(R, c))
    want = []
    for i in range(vm.dims[0]):
        for j in range(vm.dims[1]):
            for k in range(vm.dims[2]):
                cell = fcl.CollisionObject(fcl.Box(step, step, step))
                cell.setTransform(fcl.Transform((np.array([i, j, k]) + 0.5) * step))
                if fcl.collide(box, cell, fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
                    want.append((i * vm.dims[1] + j) * vm.dims[2] + k)
    got = np.nonzero(np.diff(vm.start) > 0)[0]
    assert len(want) > 10
    assert np.array_equal(got, np.array(sorted(want)))


def test_drm_interface_errors(ws, spite):
    vm = build_voxel_map(spite.vol, _region(ws), 0.08)
    d = Drm(vm, spite.E, spite.N, ws.scene.cylinder)
    c = ws.scene.object_centres()[0]
    d.add("a", c)
    assert d.edge_blocked().any()
    with pytest.raises(DrmError, match="already exists"):
        d.add("a", c)
    with pytest.raises(DrmError, match="outside the voxel grid"):
        d.update("a", c + [1.0, 0, 0])
    with pytest.raises(DrmError, match="no object named"):
        d.remove("b")
    with pytest.raises(DrmError, match="positive"):
        build_voxel_map(spite.vol, _region(ws), 0.0)
    d.remove("a")
    assert not d.edge_blocked().any()


def test_drm_margin_voxelises_the_grown_object_box(ws, spite):
    """With a safety margin the map blocks what the object's box grown by the margin touches (a superset of
    what the bare box blocks, strictly larger somewhere); a bad margin is refused."""
    vm = build_voxel_map(spite.vol, _region(ws), 0.04)
    m = 0.01
    bare, grown = Drm(vm, spite.E, spite.N, ws.scene.cylinder), Drm(vm, spite.E, spite.N, ws.scene.cylinder, margin=m)
    rng = np.random.default_rng(1)
    base = ws.scene.object_centres()
    more = 0
    for i in range(10):
        c = base[rng.integers(len(base))] + [*rng.uniform(-0.02, 0.02, 2), 0.0]
        for d in (bare, grown):
            (d.add if i == 0 else d.update)("a", c)
        box = ws.scene.cylinder.aabb_at(c)
        want = np.zeros(spite.E + spite.N, bool)
        want[vm.elements_in(box + [[-m], [m]])] = True
        assert np.array_equal(grown._count > 0, want)
        assert np.all(grown.edge_blocked() >= bare.edge_blocked())
        more += int(np.sum(grown.edge_blocked() & ~bare.edge_blocked()))
    assert more > 0
    with pytest.raises(DrmError, match="margin"):
        Drm(vm, spite.E, spite.N, ws.scene.cylinder, margin=-0.001)


def test_bench_charges_every_labeller_by_the_same_truth(ws, spite):
    """`slrs bench spite`'s quality accounting: an edge the truth refuses counts as unsound for whoever called
    it valid (SPITE, or a DRM that blocks nothing), and an unknown edge the truth accepts as a false unknown."""
    from slrs.bench import spite as bench
    from slrs.spite.labels import UNKNOWN, VALID, Spite

    s = Spite(ws, spite.vol, 0.0, True)
    s.set_arrangement(dict(zip(["a", "b"], ws.scene.object_centres()[[0, 4]])))
    lab = s.edge_labels()
    valid, unknown = np.flatnonzero(lab == VALID), np.flatnonzero(lab == UNKNOWN)
    refused = np.concatenate([valid[:3], unknown[: len(unknown) // 2]])  # what the stand-in truth calls not free

    class Truth:
        def edges_free(self, edges, objects, held):
            return ~np.isin(edges, refused)

    class Blind:  # a DRM that blocks nothing: every edge valid
        def edge_blocked(self):
            return np.zeros(s.E, bool)

    q = {k: 0 for k in ("unknown", "unknown_free", "unknown_free_sampled", "valid_checked", "unsound", "checks",
                        "held_unknown", "held_colliding", "held_colliding_sampled", "held_edges")}
    q.update({k: {0.1: 0} for k in ("drm_unknown", "drm_unknown_free", "drm_unknown_free_sampled",
                                    "drm_valid_checked", "drm_unsound")}, validator=Truth(), arrangements=[])
    bench._quality(ws, s, {0.1: Blind()}, q)
    assert q["unsound"] == 3 and q["valid_checked"] == len(valid)
    assert q["drm_unsound"][0.1] == len(refused) and q["drm_valid_checked"][0.1] == s.E
    assert q["unknown"] == len(unknown) and q["unknown_free"] == len(unknown) - len(unknown) // 2
