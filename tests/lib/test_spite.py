"""SPITE's contract: an edge labelled VALID never collides, checked by an independent dense fcl check.

The reference here builds its own fcl objects from the URDF collision meshes
(robot.bodies[k].mesh), object cylinders and shelf boxes; it shares nothing
with slrs.collision. Poses come from slrs FK, which tests/lib/test_robot.py checks
against yourdfpy.
"""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from slrs.geometry.obb import obbs_meet_box, obbs_overlap, pack_obbs
from slrs.roadmap.lazy import EdgeValidator
from slrs.spite.labels import INVALID, UNKNOWN, VALID, Spite, SpiteError
from slrs.validity.interpolation import interpolate


class DenseReference:
    """Exact collision checks with fcl objects made here, sampled at resolution/4."""

    def __init__(self, ws) -> None:
        self.ws = ws
        self.robot = ws.robot
        self.bodies = []
        self.radius = []  # bounding-sphere radius of each mesh about its link origin, for a cheap prefilter
        for b in ws.robot.bodies:
            m = fcl.BVHModel()
            m.beginModel(len(b.mesh.vertices), len(b.mesh.faces))
            m.addSubModel(np.asarray(b.mesh.vertices, float), np.asarray(b.mesh.faces, np.int32))
            m.endModel()
            self.bodies.append(fcl.CollisionObject(m))
            self.radius.append(float(np.linalg.norm(b.mesh.vertices, axis=1).max()))
        self.radius = np.array(self.radius)
        cyl = ws.scene.cylinder
        self.obj_r = float(np.hypot(cyl.radius, cyl.height / 2))
        self.cyl = cyl
        hc = ws.held.cylinder
        self.held = fcl.CollisionObject(fcl.Cylinder(hc.radius, hc.height))
        self.held_r = float(np.hypot(hc.radius, hc.height / 2))
        self.shelf = []
        for box in ws.scene.shelf_boxes:
            o = fcl.CollisionObject(fcl.Box(*box.size))
            o.setTransform(fcl.Transform(box.pose[:3, :3], box.pose[:3, 3]))
            self.shelf.append((o, box.pose[:3, 3], float(np.linalg.norm(box.half))))
        self.gripper = np.array([b.link in (ws.scene.spec.robot.gripper_links or []) for b in ws.robot.bodies])
        if not self.gripper.any():
            last = max(b.frame for b in ws.robot.bodies)
            self.gripper = np.array([b.frame == last for b in ws.robot.bodies])

    @staticmethod
    def _hit(a: fcl.CollisionObject, b: fcl.CollisionObject) -> bool:
        return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0

    def edge_collides(self, qa: np.ndarray, qb: np.ndarray, centres: np.ndarray, held: bool) -> bool:
        """Arm vs objects; if held, also the held cylinder vs objects, shelf and non-gripper links.
        (Arm vs shelf and arm vs arm are the roadmap's guarantee, not SPITE's.)"""
        Q = interpolate(qa, qb, self.ws.roadmap.resolution / 4.0)
        T = self.robot.body_poses(Q)
        objs = []
        for c in centres:
            o = fcl.CollisionObject(fcl.Cylinder(self.cyl.radius, self.cyl.height))
            o.setTransform(fcl.Transform(np.asarray(c, float)))
            objs.append((o, np.asarray(c, float)))
        HT = self.robot.tool_pose(Q) @ self.ws.held.tool_T_object if held else None
        for i in range(len(Q)):
            for k, body in enumerate(self.bodies):
                p = T[i, k, :3, 3]
                near = [o for o, c in objs if np.linalg.norm(p - c) <= self.radius[k] + self.obj_r]
                if near:
                    body.setTransform(fcl.Transform(T[i, k, :3, :3], p))
                    if any(self._hit(body, o) for o in near):
                        return True
            if held:
                hp = HT[i, :3, 3]
                self.held.setTransform(fcl.Transform(HT[i, :3, :3], hp))
                others = [o for o, c in objs if np.linalg.norm(hp - c) <= self.held_r + self.obj_r]
                others += [o for o, c, r in self.shelf if np.linalg.norm(hp - c) <= self.held_r + r]
                if any(self._hit(self.held, o) for o in others):
                    return True
                for k in np.nonzero(~self.gripper)[0]:
                    if np.linalg.norm(T[i, k, :3, 3] - hp) <= self.radius[k] + self.held_r:
                        self.bodies[k].setTransform(fcl.Transform(T[i, k, :3, :3], T[i, k, :3, 3]))
                        if self._hit(self.bodies[k], self.held):
                            return True
        return False


@pytest.fixture(scope="module")
def ref(ws):
    return DenseReference(ws)


def _near_edges(ws, edges: np.ndarray, centres: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Half the edges whose endpoint tool positions come closest to an object, half random (all distinct)."""
    if len(edges) <= n:
        return edges
    rm = ws.roadmap
    tip = ws.robot.tool_pose(rm.nodes)[:, :3, 3]
    d = np.linalg.norm(tip[rm.edges[edges]][:, :, None, :] - centres[None, None], axis=-1).min(axis=(1, 2))
    close = edges[np.argsort(d)[: n // 2]]
    rest = np.setdiff1d(edges, close)
    return np.concatenate([close, rng.choice(rest, n - len(close), replace=False)])


poses = st.lists(st.tuples(st.integers(0, 15), st.floats(-0.04, 0.04), st.floats(-0.04, 0.04),
                           st.floats(0.0, 0.05)), min_size=1, max_size=4)


@pytest.mark.slow
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(poses=poses, held=st.booleans(), seed=st.integers(0, 2**31 - 1))
def test_valid_edges_are_collision_free_under_a_dense_independent_check(ws, spite, ref, poses, held, seed):
    base = ws.scene.object_centres()
    centres = np.stack([base[p % len(base)] + [dx, dy, dz] for p, dx, dy, dz in poses])
    spite.set_arrangement({f"o{i}": c for i, c in enumerate(centres)})
    lab = spite.edge_labels(held)
    valid = np.nonzero(lab == VALID)[0]
    rng = np.random.default_rng(seed)
    sample = _near_edges(ws, valid, centres, 24, rng)
    rm = ws.roadmap
    bad = [int(e) for e in sample
           if ref.edge_collides(rm.nodes[rm.edges[e, 0]], rm.nodes[rm.edges[e, 1]], centres, held)]
    assert bad == [], f"edges labelled VALID collide: {bad} (objects {centres.tolist()}, held={held})"
    # Not vacuous: something near the objects is unknown.
    assert (lab == UNKNOWN).any()


def _points_outside(ws, vol, edges) -> int:
    """Sub-sampled mesh vertices (and held-cylinder rim points) that, at 8 points per volume step, lie
    outside every box of their frame at the nearest volume sample."""
    from slrs.spite.volumes import spite_parts

    rm = ws.roadmap
    S = vol.samples
    starts = {}
    for k, e in zip(vol.chunk_start, vol.chunk_elem):
        starts.setdefault(int(e), int(k))
    parts = spite_parts(ws)
    outside = 0
    for e in edges:
        qa, qb = rm.nodes[rm.edges[e, 0]], rm.nodes[rm.edges[e, 1]]
        s0 = starts[int(e)]
        n_samples = int(vol.chunk_stop[vol.chunk_elem == e].max() - s0)
        t = np.linspace(0.0, 1.0, 8 * (n_samples - 1) + 1)
        Q = qa + t[:, None] * (qb - qa)
        T = ws.robot.body_poses(Q)
        nearest = s0 + np.rint(t * (n_samples - 1)).astype(int)
        for k, body in enumerate(ws.robot.bodies):
            verts = body.mesh.vertices[:: max(1, len(body.mesh.vertices) // 60)]
            W = np.einsum("nij,vj->nvi", T[:, k, :3, :3], verts) + T[:, k, None, :3, 3]
            same = np.nonzero(parts.frame[:-1] == body.frame)[0]
            inside = np.zeros(W.shape[:2], bool)
            for p in same:
                X = vol.boxes(p * S + nearest)
                c, R, h = X[:, :3], X[:, 3:12].reshape(-1, 3, 3), X[:, 12:15]
                local = np.einsum("nij,nvi->nvj", R, W - c[:, None])
                inside |= np.all(np.abs(local) <= h[:, None] + 1e-7, axis=2)
            outside += int(np.sum(~inside))
        # The held cylinder: points on its rims and axis, in its frame, then carried by the tool.
        cyl = ws.held.cylinder
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        rim = np.concatenate([np.stack([cyl.radius * np.cos(a), cyl.radius * np.sin(a), np.full(16, z)], 1)
                              for z in (-cyl.height / 2, 0.0, cyl.height / 2)])
        H = ws.robot.tool_pose(Q) @ ws.held.tool_T_object
        W = np.einsum("nij,vj->nvi", H[:, :3, :3], rim) + H[:, None, :3, 3]
        X = vol.boxes((parts.count - 1) * S + nearest)
        local = np.einsum("nij,nvi->nvj", X[:, 3:12].reshape(-1, 3, 3), W - X[:, None, :3])
        outside += int(np.sum(~np.all(np.abs(local) <= X[:, None, 12:15] + 1e-7, axis=2)))
    return outside


@pytest.mark.slow
def test_swept_boxes_contain_every_mesh_vertex_between_samples(ws, spite):
    """The inflation bound itself: at 8 points per volume step, every (sub-sampled) vertex of every body
    lies in a box of its frame at the nearest volume sample. And the check can fail: with the stored
    inflation halved (a mutant of the bound) vertices do leave the boxes."""
    import dataclasses

    edges = np.random.default_rng(3).choice(len(ws.roadmap.edges), 30, replace=False)
    assert _points_outside(ws, spite.vol, edges) == 0
    shrunk = dataclasses.replace(spite.vol, extra=spite.vol.extra // 2)
    assert _points_outside(ws, shrunk, edges[:10]) > 0


def _random_boxes(rng, n):
    from scipy.spatial.transform import Rotation

    c = rng.uniform(-0.3, 0.3, (n, 3))
    R = Rotation.random(n, random_state=int(rng.integers(1 << 30))).as_matrix()
    h = rng.uniform(0.005, 0.2, (n, 3))
    return c, R, h


def _fcl_box(c, R, h):
    o = fcl.CollisionObject(fcl.Box(*(2 * h)))
    o.setTransform(fcl.Transform(R, c))
    return o


def test_box_tests_agree_with_fcl():
    rng = np.random.default_rng(0)
    c, R, h = _random_boxes(rng, 400)
    lo = rng.uniform(-0.15, 0.0, 3)
    box = np.stack([lo, lo + rng.uniform(0.02, 0.2, 3)])
    cell = _fcl_box((box[0] + box[1]) / 2, np.eye(3), (box[1] - box[0]) / 2)
    ref = np.array([fcl.collide(_fcl_box(c[i], R[i], h[i]), cell, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
                    for i in range(len(c))])
    assert 0.1 < ref.mean() < 0.9
    got = obbs_meet_box(pack_obbs(c, R, h, np.float64), box)
    assert np.array_equal(got, ref)
    # One box per oriented box (the DRM build's form): each against its own cell.
    lo = rng.uniform(-0.15, 0.0, (len(c), 3))
    boxes = np.stack([lo, lo + rng.uniform(0.02, 0.2, (len(c), 3))], axis=1)
    cells = [_fcl_box(boxes[i].mean(0), np.eye(3), (boxes[i, 1] - boxes[i, 0]) / 2) for i in range(len(c))]
    ref_rows = np.array([fcl.collide(_fcl_box(c[i], R[i], h[i]), cells[i], fcl.CollisionRequest(),
                                     fcl.CollisionResult()) > 0 for i in range(len(c))])
    assert 0.1 < ref_rows.mean() < 0.9
    assert np.array_equal(obbs_meet_box(pack_obbs(c, R, h, np.float64), boxes), ref_rows)
    c2, R2, h2 = _random_boxes(rng, 400)
    ref2 = np.array([fcl.collide(_fcl_box(c[i], R[i], h[i]), _fcl_box(c2[i], R2[i], h2[i]), fcl.CollisionRequest(),
                                 fcl.CollisionResult()) > 0 for i in range(len(c))])
    assert np.array_equal(obbs_overlap(c, R, h, c2, R2, h2), ref2)


def test_moving_an_object_away_restores_the_labels(ws, spite):
    base = ws.scene.object_centres()
    spite.set_arrangement({})
    assert np.all(spite.edge_labels() == VALID)
    empty_held = spite.edge_labels(held=True).copy()
    spite.add("a", base[3])
    blocked = spite.edge_labels() == UNKNOWN
    assert blocked.any()
    spite.add("b", base[9])
    spite.update("a", base[14])
    spite.update("a", base[3])
    spite.remove("b")
    assert np.array_equal(spite.edge_labels() == UNKNOWN, blocked)
    spite.remove("a")
    assert np.all(spite.edge_labels() == VALID) and np.all(spite.node_labels() == VALID)
    assert np.array_equal(spite.edge_labels(held=True), empty_held)


def test_labels_do_not_depend_on_the_order_of_moves(ws, spite):
    base = ws.scene.object_centres()
    spite.set_arrangement({"x": base[0], "y": base[5], "z": base[10]})
    spite.update("x", base[7])
    spite.update("z", base[1])
    a = spite.edge_labels(), spite.node_labels(True)
    fresh = Spite(ws, spite.vol, 0.0, True)
    fresh.set_arrangement({"z": base[1], "x": base[7], "y": base[5]})
    assert np.array_equal(fresh.edge_labels(), a[0]) and np.array_equal(fresh.node_labels(True), a[1])


def test_semi_lazy_validation_marks_invalid_and_clears_it_when_the_object_moves(ws, spite, ref):
    """Known answer from the grasp tables: an object at p blocks the approach edge of grasp g."""
    rm, gs = ws.roadmap, ws.grasps
    base = ws.scene.object_centres()
    g, p = (int(x[0]) for x in np.nonzero(gs.pick_blockers[:, :, 0]))
    pre, grasp = int(rm.pregrasp_node[g]), int(rm.grasp_node[g])
    e = rm.edge_of(pre, grasp)
    assert ref.edge_collides(rm.nodes[pre], rm.nodes[grasp], base[p][None], False)
    spite.set_arrangement({"blocker": base[p]})
    assert spite.edge_labels()[e] == UNKNOWN
    validator = EdgeValidator(ws)
    res = spite.validate_path(pre, grasp, validator)
    assert validator.checks >= 1 and res.searches >= 2
    assert spite.edge_labels()[e] == INVALID
    if res.nodes is not None:
        assert res.nodes[0] == pre and res.nodes[-1] == grasp
        for u, v in zip(res.nodes[:-1], res.nodes[1:]):
            assert not ref.edge_collides(rm.nodes[u], rm.nodes[v], base[p][None], False)
    assert spite.best_path(pre, grasp) is None or e not in spite.best_path(pre, grasp).edges
    far = int(np.argmax(np.linalg.norm(base - base[p], axis=1)))
    spite.update("blocker", base[far])
    assert spite.edge_labels()[e] != INVALID


def test_best_path_prefers_valid_edges_and_reports_the_ratio(ws, spite):
    rm = ws.roadmap
    base = ws.scene.object_centres()
    spite.set_arrangement({"a": base[2], "b": base[8]})
    a, b = int(rm.home_node), int(rm.pregrasp_node[len(rm.pregrasp_node) // 2])
    est = spite.best_path(a, b)
    assert est is not None and est.nodes[0] == a and est.nodes[-1] == b
    lab = spite.edge_labels()
    assert np.array_equal(est.labels, lab[est.edges])
    assert est.likelihood == pytest.approx(np.mean(lab[est.edges] == VALID))
    assert [rm.edge_of(u, v) for u, v in zip(est.nodes[:-1], est.nodes[1:])] == est.edges
    same = spite.best_path(a, a)
    assert same.nodes == [a] and same.edges == [] and same.likelihood == 1.0


@pytest.mark.parametrize("call, match", [
    (lambda s: s.update("ghost", np.zeros(3)), "no object named 'ghost'"),
    (lambda s: s.remove("ghost"), "no object named 'ghost'"),
    (lambda s: s.add("a", np.array([0.5, 0.0, 0.3])), "already exists"),
    (lambda s: s.update("a", np.array([np.nan, 0.0, 0.3])), "not finite"),
    (lambda s: s.add("c", np.array([0.5, np.inf, 0.3])), "not finite"),
    (lambda s: s.update("a", np.array([50.0, 0.0, 0.3])), "far outside the workspace"),
    (lambda s: s.update("a", np.zeros(2)), r"shape \(3,\)"),
    (lambda s: s.set_arrangement({"a": np.array([0.5, 0.0, 0.3]), "b": np.array([0.0, 0.0, -40.0])}), "far outside"),
    (lambda s: s.best_path(0, 10**7), "not a roadmap node"),
])
def test_bad_input_raises_and_leaves_labels_unchanged(ws, spite, call, match):
    base = ws.scene.object_centres()
    spite.set_arrangement({"a": base[6]})
    before = spite.edge_labels().copy(), spite.edge_labels(True).copy(), spite.objects
    with pytest.raises(SpiteError, match=match):
        call(spite)
    assert np.array_equal(spite.edge_labels(), before[0]) and np.array_equal(spite.edge_labels(True), before[1])
    assert spite.objects.keys() == before[2].keys() and np.array_equal(spite.objects["a"], before[2]["a"])


def test_build_is_cached_on_the_workspace_key(ws, spite):
    again = Spite.build(ws)
    assert again.cached
    assert np.array_equal(again.vol.offset, spite.vol.offset) and np.array_equal(again.vol.extra, spite.vol.extra)


def test_update_engines_agree_with_a_brute_force_box_scan(ws, spite):
    """The compiled and the numpy engine block exactly what testing every box of every chunk whose
    bounds meet the query finds (bounds by a linear scan, not the tree)."""
    from slrs.geometry.bvh import brute_force_query, expand_ranges
    from slrs.spite import kernel

    vol, tree = spite.vol, spite.vol.tree
    K, S = len(vol.chunk_elem), vol.samples
    item_lo = np.empty_like(tree.item_lo)
    item_hi = np.empty_like(tree.item_hi)
    item_lo[tree.order], item_hi[tree.order] = tree.item_lo, tree.item_hi
    engines = ["numpy"] + (["numba"] if kernel.ENGINE == "numba" else [])
    rng = np.random.default_rng(5)
    base = ws.scene.object_centres()
    mark = np.zeros(2 * (spite.E + spite.N), bool)
    for i in range(6):
        c = base[rng.integers(len(base))] + [*rng.uniform(-0.04, 0.04, 2), 0.0]
        box = ws.scene.cylinder.aabb_at(c) if i % 2 else ws.scene.cylinder.aabb_at(c) * [[1.0], [1.0]] + [[0], [0.03]]
        items = brute_force_query(item_lo, item_hi, box)
        part, ch = items // K, items % K
        rows, owner = expand_ranges(part * S + vol.chunk_start[ch], part * S + vol.chunk_stop[ch])
        hit = obbs_meet_box(vol.boxes(rows), box)
        want = np.unique((vol.chunk_elem[ch].astype(np.int64) * 2 + (part == vol.parts - 1))[owner[hit]])
        assert len(want) > 0
        for eng in engines:
            got, _, _ = kernel.blocked_keys(vol, box, mark, eng)
            assert np.array_equal(got, want), eng
            assert not mark.any()


@pytest.mark.slow
def test_compiled_and_numpy_moves_keep_the_same_counts_and_marks(ws, spite):
    """One move sequence (adds, jittered moves, a rotated pose, removals) through both engines' move_keys:
    the same blocked keys, blocker counts and cleared exact-check marks (three modes: empty arm, two holds)."""
    from slrs.spite import kernel

    if kernel.ENGINE != "numba":
        pytest.skip("numba not available")
    vol, n = spite.vol, 2 * (spite.E + spite.N)
    base = ws.scene.object_centres()
    state = {}
    for eng in ("numba", "numpy"):
        count = np.zeros(n, np.int32)
        marks = [np.ones((3, n // 2), bool), np.ones((3, n // 2), bool)]
        keys: dict[int, np.ndarray] = {}
        r = np.random.default_rng(11)
        seen = []
        for step in range(12):
            o = int(r.integers(3))
            if step % 5 == 4 and o in keys:
                kernel.move_keys(vol, None, keys.pop(o), count, *marks, np.zeros(n, bool), np.empty(n, np.int64), eng)
                continue
            c = base[r.integers(len(base))] + [*r.uniform(-0.03, 0.03, 2), 0.0]
            box = ws.scene.cylinder.aabb_at(c)
            keys[o] = kernel.move_keys(vol, box, keys.get(o, np.zeros(0, np.int64)), count, *marks,
                                       np.zeros(n, bool), np.empty(n, np.int64), eng)
            seen.append(keys[o])
        state[eng] = (count, marks, seen)
    (c1, m1, s1), (c2, m2, s2) = state["numba"], state["numpy"]
    assert all(np.array_equal(a, b) for a, b in zip(s1, s2))
    assert np.array_equal(c1, c2) and np.array_equal(m1[0], m2[0]) and np.array_equal(m1[1], m2[1])
    assert c1.min() >= 0 and c1.max() > 0 and not m1[1][0].all() and m1[1][0].any()


def test_held_object_just_above_its_board_is_settled_at_build_time(ws, spite, ref):
    """Carried into its grasp pose the object hangs 2 mm above its board, far less than half a volume step
    of motion: the per-sample clearance test can decide none of the edges at a grasp node. What the statics
    decide is settled at build time (ws.motion), so while holding they are VALID or INVALID with no object
    about, never UNKNOWN. Those declared free are free under the dense reference; and the reference does
    find collisions among those declared colliding, so calling everything free would fail here."""
    from slrs.spite.held_static import STATIC_FREE, STATIC_HIT, STATIC_UNKNOWN

    rm, hs = ws.roadmap, spite.vol.held_static
    approach = np.flatnonzero(np.isin(rm.edges, rm.grasp_node).any(axis=1))
    assert len(approach) > 100
    assert np.mean(hs[approach] == STATIC_UNKNOWN) <= 0.05
    spite.set_arrangement({})
    lab = spite.edge_labels(held=True)[approach]
    assert np.array_equal(lab == VALID, hs[approach] == STATIC_FREE)
    assert np.array_equal(lab == INVALID, hs[approach] == STATIC_HIT)
    rng = np.random.default_rng(2)
    free = rng.choice(approach[hs[approach] == STATIC_FREE], 12, replace=False)
    nowhere = np.zeros((0, 3))
    bad = [int(e) for e in free if ref.edge_collides(rm.nodes[rm.edges[e, 0]], rm.nodes[rm.edges[e, 1]], nowhere, True)]
    assert bad == [], f"edges settled free while holding collide: {bad}"
    hit = approach[hs[approach] == STATIC_HIT]
    assert any(ref.edge_collides(rm.nodes[rm.edges[e, 0]], rm.nodes[rm.edges[e, 1]], nowhere, True) for e in hit)


def test_packed_layout_keeps_every_item_bound_and_the_tree(ws, spite):
    """The compiled walk's layout (kernel.packed): each item's uint8 bounds, decoded as the kernel decodes them,
    contain its float32 bounds (a chunk it drops would be an object the labels miss); nodes sit in depth-first
    pre-order with the same boxes and children; each item's boxes are its chunk's, in order."""
    from slrs.geometry.bvh import expand_ranges
    from slrs.spite import kernel

    t, vol = spite.vol.tree, spite.vol
    nf, ni, lq, ib, pf, pi, bx, ba, base, unit, cu = kernel.packed(vol)
    pre = kernel.preorder(t.children)
    assert np.array_equal(np.sort(pre), np.arange(t.nodes))
    assert np.array_equal(nf[pre, 0:3], t.lo) and np.array_equal(ni[pre, 8], t.start)
    inner = t.children[:, 0] >= 0
    assert np.array_equal(ni[pre[inner], 6], pre[inner] + 1)  # first child right after its parent
    assert np.array_equal(ni[pre[inner], 7], pre[t.children[inner, 1]])
    leaves = np.flatnonzero(~inner)
    owner = pre[np.repeat(leaves, t.stop[leaves] - t.start[leaves])]
    at = np.concatenate([np.arange(a, b) for a, b in zip(t.start[leaves], t.stop[leaves])])
    lo = lq[owner, 0:3] + ib[at, 0:3] * lq[owner, 3:6]
    hi = lq[owner, 0:3] + ib[at, 3:6] * lq[owner, 3:6]
    assert np.all(lo <= t.item_lo[at]) and np.all(hi >= t.item_hi[at])
    assert np.mean(hi - lo) < 1.05 * np.mean(t.item_hi - t.item_lo) + 1e-3  # and barely looser
    item = t.order.astype(np.int64)
    K, S = len(vol.chunk_elem), vol.samples
    part, ch = item // K, item % K
    rows, _ = expand_ranges(part * S + vol.chunk_start[ch], part * S + vol.chunk_stop[ch])
    assert np.array_equal(bx[:, 0:3], vol.offset[rows]) and np.array_equal(bx[:, 3:6], vol.quat[rows])
    assert np.array_equal(bx[:, 7], vol.extra[rows, 2])
    assert np.array_equal(pi[:, 3], vol.chunk_elem[ch] * 2 + (part == vol.parts - 1))
    # Each box's uint8 world bounds, decoded in its chunk's frame, contain the box (its 8 corners).
    pos = np.repeat(np.arange(t.size), pi[:, 5] & 255)
    pick = np.random.default_rng(7).choice(len(rows), 20_000, replace=False)
    X = vol.boxes(rows[pick])
    corners = X[:, None, :3] + np.einsum("nij,ncj->nci", X[:, 3:12].reshape(-1, 3, 3),
                                         kernel_corners()[None] * X[:, None, 12:15])
    frame_lo, step = pf[pos[pick], 6:9].astype(float), pf[pos[pick], 9:12].astype(float)
    assert np.all(frame_lo[:, None] + ba[pick, None, 0:3] * step[:, None] <= corners)
    assert np.all(frame_lo[:, None] + ba[pick, None, 3:6] * step[:, None] >= corners)


def kernel_corners() -> np.ndarray:
    return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def test_bench_targets_check_each_number_against_its_bound():
    """`slrs bench spite`'s "targets": each bound decided by its own number (a record at the bounds passes, and
    nudging any one number past its bound fails that target alone); the 100k row is judged only when present."""
    from slrs.bench.spite import targets

    r = {"spite_update_ms_median": 0.25, "spite_update_ms_p95": 1.0, "spite_faster_than_every_drm": True,
         "false_unknown_rate": 0.15, "spite_sharper_than_every_drm": True, "held_unknown_share": 0.15,
         "held_true_collision_share": 0.1, "unsound_edges": 0}
    assert all(targets(r).values()) and "scaling_100k_le_0.5ms" not in targets(r)
    worse = {"spite_update_ms_median": 0.26, "spite_update_ms_p95": 1.01, "false_unknown_rate": 0.151,
             "held_unknown_share": 0.151, "unsound_edges": 1, "spite_faster_than_every_drm": False}
    for k, v in worse.items():
        failed = [name for name, ok in targets({**r, k: v}).items() if not ok]
        assert len(failed) == 1, (k, failed)
    big = {**r, "scaling": [{"edges": 1_000, "update_ms_median": 0.9}, {"edges": 101_019, "update_ms_median": 0.5}]}
    assert targets(big)["scaling_100k_le_0.5ms"]
    big["scaling"][1]["update_ms_median"] = 0.51
    assert not targets(big)["scaling_100k_le_0.5ms"]


def test_compiled_quaternion_decoding_is_the_stored_formats():
    """The compiled kernel decodes quaternions with its own copy of obb.quat_unpack (math.sqrt for ** 0.5):
    bit for bit the same as the numpy decoding the boxes were encoded against, for all four dropped
    components, the clamp at zero and the extreme codes."""
    from slrs.geometry.obb import quat_unpack
    from slrs.spite import kernel

    if kernel.ENGINE != "numba":
        pytest.skip("numba not available")
    import numba

    rng = np.random.default_rng(4)
    c = rng.integers(-32768, 32768, (20_000, 3))
    c[:4] = [[32767, 32767, 32767], [-32768, -32768, -32768], [0, 0, 0], [1, 1, 0]]
    compiled = numba.njit(kernel._unpack_sqrt)
    got = np.array([compiled(*map(int, row)) for row in c])
    want = np.stack(quat_unpack(c[:, 0], c[:, 1], c[:, 2]), axis=1)
    assert np.array_equal(got, want)
    assert len(np.unique((c[:, 0] & 1) + 2 * (c[:, 1] & 1))) == 4
