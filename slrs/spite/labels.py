"""SPITE dynamic roadmap (Ashur et al., WAFR 2024): live validity labels for every roadmap edge and node.

The swept volumes it queries are built by slrs.spite.volumes.

Update, per object move: the tree gives the chunks whose bounds meet the
object's box, an exact vectorised separating-axis test of their oriented boxes
against that box decides which elements the object blocks, and per-object
blocker lists plus per-element counters make moving an object away restore
what it blocked. Labels:

- VALID: no object's box, grown by the safety margin, meets the element's outer approximation
  (guaranteed to keep the margin from every object);
- UNKNOWN: some object's grown box meets it (may or may not collide);
- INVALID: a continuous-time check (ws.motion, the whole motion with the safety margin) found it
  not free; cleared when an object that blocked it at the time moves or is removed.

Exact results are remembered by who was in the way: an element's result depends only on
the objects whose grown boxes meet its outer approximation (no other object can touch
it), so each result is kept with those objects' shapes and poses (per way of holding),
and when the same objects stand in the same places again, the result comes back
without a check (INVALID or checked free). A search returns to the same few placements
over and over, so this is what lets sLRS know a move fails before validating it again.

With `held=True` (or a `Held`: how the arm holds the carried object) the labels
are for carrying: the held part's boxes count too, and what the held object does against the
static obstacles and the arm itself (which no object move changes) was settled
at build time for every way of holding (slrs.spite.held_static: fcl at the samples,
then the continuous-time checker ws.motion for the rest): INVALID where it is not
free, UNKNOWN only where ways of holding disagree. Exact results are kept per way of
holding, since a free check with one held shape says nothing about another.

Objects have shapes: each is queried with its shape's bounding box at its pose
(`add(name, pose_or_centre, shape)`, or a `Placed`); a bare centre means the
scene's first shape, upright.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from slrs.core import cache
from slrs.core.errors import SlrsError
from slrs.core.progress import ProgressFn, no_progress
from slrs.geometry.shapes import Placed, Shape
from slrs.roadmap.lazy import EdgeValidator, LazyPath, lazy_shortest_path, path_edges
from slrs.spite.held_static import STATIC_HIT, STATIC_UNKNOWN
from slrs.spite.kernel import blocked_keys, move_keys
from slrs.spite.volumes import CHUNK, SUBSTEPS, Volumes, build_volumes, volumes_key
from slrs.validity.collision import Held, held_or_none
from slrs.workspace import Workspace

VALID, UNKNOWN, INVALID = 0, 1, 2

UNKNOWN_PENALTY = 4.0  # best_path cost of an unknown edge: length * (1 + penalty)
WORKSPACE_MARGIN = 1.0  # m beyond the swept volumes' bounds where an object centre is still accepted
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
class _Blocked:
    """What one object blocks: elements met by arm boxes, and by held-object boxes."""

    arm: np.ndarray
    held: np.ndarray


_NONE = np.zeros(0, np.int64)
_EYE3 = np.eye(3).tobytes()
_EYE4 = np.eye(4)


def _split(keys: np.ndarray) -> _Blocked:
    """Keys element * 2 + (1 if held part else 0) as elements blocked by arm boxes and by held boxes."""
    held = (keys & 1).astype(bool)
    return _Blocked(keys[~held] >> 1, keys[held] >> 1)


class Spite:
    """The dynamic roadmap over one workspace's roadmap; objects are placed shapes named by the caller."""

    def __init__(self, ws: Workspace, vol: Volumes, build_s: float, cached: bool) -> None:
        self.ws = ws
        self.vol = vol
        self.build_s = build_s
        self.cached = cached
        rm = ws.roadmap
        self.E, self.N = len(rm.edges), len(rm.nodes)
        self._objects: dict[str, Placed] = {}
        self._keys: dict[str, np.ndarray] = {}  # what each object blocks: sorted keys element * 2 + (1 if held part)
        n_el = self.E + self.N
        # Blockers per key, so per element: by arm boxes (even keys) and by held-object boxes (odd keys).
        self._count = np.zeros(2 * n_el, np.int32)
        self._arm_count = self._count[0::2]
        self._held_count = self._count[1::2]
        # Exact-check results, per mode (0: empty arm, 1, 2, ...: holding, one per way of holding):
        # INVALID marks, checked-free marks, and held-object-vs-static failures.
        self._modes: dict[tuple, int] = {self._hold_key(ws.held): 1}
        self._set_marks(np.zeros((n_el, 2, 2), bool))
        self._static_invalid_held = np.zeros((2, n_el), bool)
        # The memory of exact results: per key, the XOR of the ids of the objects blocking it (an id per
        # distinct shape and pose), and (mode, element, those signatures) -> free.
        self._sig = np.zeros(2 * n_el, np.uint64)
        self._oid: dict[str, int] = {}
        self._ids: dict[tuple, int] = {}
        self._id_rng = np.random.default_rng(0x5917E)
        self._memo: dict[tuple[int, ...], bool] = {}
        self._has_memo = np.zeros(n_el, bool)
        self.recalled = 0  # exact results brought back by the memory (each one an exact check not needed)
        self._lengths = rm.lengths
        self._scratch = np.zeros(2 * (self.E + self.N), bool)  # blocked_by_box's marks, kept all False between calls
        self._default_shape = ws.scene.shapes[0]
        self._out = np.empty(2 * (self.E + self.N), np.int64)  # and the kernel's output buffer
        self._upright: dict[Shape, np.ndarray] = {}  # each shape's bounds at the identity pose
        m = ws.motion.margin
        self._grow = np.array([[-m, -m, -m], [m, m, m]])  # the safety margin around every object box
        root = np.stack([vol.tree.lo[0], vol.tree.hi[0]]).astype(float) if vol.tree.size else np.zeros((2, 3))
        self.bounds = root + np.array([[-WORKSPACE_MARGIN], [WORKSPACE_MARGIN]])
        self._bounds_list = self.bounds.tolist()

    # -- construction ---------------------------------------------------------------------------

    def fresh(self) -> Spite:
        """A SPITE on the same built volumes with no objects placed and no remembered exact checks: a query
        that starts from it does not depend on what earlier queries did to this one."""
        return type(self)(self.ws, self.vol, self.build_s, self.cached)

    @classmethod
    def build(cls, ws: Workspace, progress: ProgressFn = no_progress, use_cache: bool = True,
              chunk: int = CHUNK, substeps: int = SUBSTEPS) -> Spite:
        """Build (or load from the cache, keyed on the workspace) the swept volumes and the tree.

        use_cache=False rebuilds without looking, and refreshes the cache with the result.
        """
        t0 = time.perf_counter()
        key = volumes_key(ws, chunk, substeps)
        with cache.building("spite", key):  # a process building the same entry finishes first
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
        """Current objects: name -> centre (3,) (a copy)."""
        return {k: v.pose[:3, 3].copy() for k, v in self._objects.items()}

    @property
    def placed(self) -> dict[str, Placed]:
        """Current objects: name -> placed shape."""
        return dict(self._objects)

    def _check_centre(self, name: str, centre: np.ndarray | Placed, shape: Shape | None = None) -> Placed:
        """The object as a placed shape, from a centre (3,), a pose (4, 4) or a Placed; checked finite and near."""
        if isinstance(centre, Placed):
            shape, centre = centre.shape, centre.pose
        elif type(centre) is np.ndarray and centre.shape == (3,) and centre.dtype == np.float64:
            fast = self._fast_centre(name, centre, shape)
            if fast is not None:
                return fast
        try:
            c = np.asarray(centre, dtype=float)
        except (TypeError, ValueError):
            raise SpiteError(f"object {name!r}: centre {centre!r} is not a 3-vector of numbers") from None
        if c.shape not in ((3,), (4, 4)):
            raise SpiteError(f"object {name!r}: centre must have shape (3,) (or a pose (4, 4)), got {c.shape}")
        if not np.all(np.isfinite(c)):
            raise SpiteError(f"object {name!r}: centre {c.tolist()} is not finite")
        T = c if c.shape == (4, 4) else None
        if T is None:
            T = np.eye(4)
            T[:3, 3] = c
        elif not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6) or np.any(T[3] != [0, 0, 0, 1]):
            raise SpiteError(f"object {name!r}: pose is not a rigid transform")
        t = T[:3, 3]
        if np.any(t < self.bounds[0]) or np.any(t > self.bounds[1]):
            raise SpiteError(
                f"object {name!r}: centre {np.round(t, 3).tolist()} is far outside the workspace "
                f"(bounds {np.round(self.bounds, 2).tolist()})")
        return Placed(self._default_shape if shape is None else shape, T, name)

    def _fast_centre(self, name: str, c: np.ndarray, shape: Shape | None) -> Placed | None:
        """A bare float64 centre inside the bounds, checked with scalar arithmetic (the update hot path);
        None sends anything else through the full check (and its error messages)."""
        lo, hi = self._bounds_list
        x, y, z = float(c[0]), float(c[1]), float(c[2])
        if not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]):  # NaN fails too
            return None
        T = _EYE4.copy()
        T[0, 3], T[1, 3], T[2, 3] = x, y, z
        return Placed(self._default_shape if shape is None else shape, T, name)

    def _upright_box(self, shape: Shape, c: np.ndarray) -> np.ndarray | None:
        """_object_box of `shape` upright at the float64 centre c (3,), or None when c is outside the bounds
        (NaN too) or the shape is unhashable: those take the full check and its error messages."""
        lo, hi = self._bounds_list
        x, y, z = c.tolist()
        if not (lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]):
            return None
        try:
            b = self._upright.get(shape)
        except TypeError:
            return None
        if b is None:
            b = self._upright[shape] = shape.aabb(np.eye(4)) + self._grow
        return b + c

    def query_box(self, name: str) -> np.ndarray:
        """The axis-aligned box (2, 3) placed object `name` is queried with: its bounds grown by the safety
        margin, so what it blocks can be shown box by box."""
        return self._object_box(self.placed[name])

    def _object_box(self, c: Placed) -> np.ndarray:
        """The axis-aligned box (2, 3) an object is queried with: its shape's bounds at its pose, grown by the
        safety margin (an element clear of the grown box keeps the margin from the object)."""
        if c.pose[:3, :3].tobytes() == _EYE3:  # upright: the cached bounds, moved
            try:
                b = self._upright.get(c.shape)
                if b is None:
                    b = self._upright[c.shape] = c.shape.aabb(np.eye(4)) + self._grow
                return b + c.pose[:3, 3]
            except TypeError:  # an unhashable shape
                pass
        return c.aabb() + self._grow

    def _check_name(self, name: str, present: bool) -> None:
        if not isinstance(name, str):
            raise SpiteError(f"object name must be a string, got {name!r}")
        if present and name not in self._objects:
            known = ", ".join(sorted(self._objects)) or "none"
            raise SpiteError(f"no object named {name!r} (objects: {known})")
        if not present and name in self._objects:
            raise SpiteError(f"object {name!r} already exists; use update() to move it")

    def add(self, name: str, centre: np.ndarray | Placed, shape: Shape | None = None) -> None:
        """Place a new object (a centre, a pose, or a Placed; default shape: the scene's first) and block
        the elements whose volumes it meets."""
        self._check_name(name, present=False)
        c = self._check_centre(name, centre, shape)
        self._place(name, c)

    def update(self, name: str, centre: np.ndarray | Placed, shape: Shape | None = None) -> None:
        """Move an object (keeping its shape unless given): release what it blocked, then block what it meets."""
        o = self._objects.get(name) if type(name) is str else None
        if o is None:
            self._check_name(name, present=True)  # raises
            return
        if shape is None and type(centre) is np.ndarray and centre.shape == (3,) and centre.dtype == np.float64:
            box = self._upright_box(o.shape, centre)  # the hot path: a bare centre, the object's shape upright
            if box is not None:
                T = _EYE4.copy()
                T[:3, 3] = centre
                self._move(name, Placed(o.shape, T, name), box)
                return
        c = self._check_centre(name, centre, shape or o.shape)
        self._move(name, c)

    def remove(self, name: str) -> None:
        """Take an object away, restoring the elements only it blocked."""
        self._check_name(name, present=True)
        self._release(name)
        del self._objects[name]

    def set_arrangement(self, centres: Mapping[str, np.ndarray | Placed]) -> None:
        """Add, move and remove objects so that exactly `centres` are present (all checked before any change).

        Values are centres, poses or placed shapes (a centre or pose keeps the object's shape, or is the default)."""
        checked = {}
        for name, c in centres.items():
            if not isinstance(name, str):
                raise SpiteError(f"object name must be a string, got {name!r}")
            keep = self._objects[name].shape if name in self._objects else None
            checked[name] = self._check_centre(name, c, keep)
        for name in [n for n in self._objects if n not in checked]:
            self.remove(name)
        for name, c in checked.items():
            if name not in self._objects:
                self._place(name, c)
            elif not (np.array_equal(self._objects[name].pose, c.pose) and self._objects[name].shape == c.shape):
                self._move(name, c)

    def blocked(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Elements (edges e, nodes E + n) object `name` blocks: by arm boxes, and by held-object boxes."""
        self._check_name(name, present=True)
        blk = _split(self._keys[name])
        return blk.arm, blk.held

    def _move(self, name: str, c: Placed | None, box: np.ndarray | None = None) -> None:
        """Release what `name` blocked (if present), then block what `c` meets (unless None; `box`: its
        _object_box if known), in one kernel call: counts and exact-check marks change only where the object's
        blocking did (slrs.spite.kernel)."""
        old = self._keys.pop(name, _NONE)
        if c is not None and box is None:
            box = self._object_box(c)
        new = move_keys(self.vol, box, old, self._count, self._invalid, self._verified, self._scratch, self._out)
        self._keys[name] = new
        if len(old):
            self._sig[old] ^= np.uint64(self._oid[name])
        if c is None:
            del self._keys[name]
            self._oid.pop(name, None)
        else:
            self._objects[name] = c
            self._oid[name] = oid = self._object_id(c)
            if len(new):
                self._sig[new] ^= np.uint64(oid)
        if self._memo:
            self._recall(np.concatenate([old, new]) >> 1)

    def _object_id(self, c: Placed) -> int:
        """A random 64-bit id per distinct (shape, pose): the memory's name for "this object, standing here"."""
        key: tuple = (c.shape, c.pose.tobytes())
        try:
            oid = self._ids.get(key)
        except TypeError:  # an unhashable shape: known by identity
            key = (id(c.shape), key[1])
            oid = self._ids.get(key)
        if oid is None:
            oid = self._ids[key] = int(self._id_rng.integers(1, 2**63)) * 2 + 1
        return oid

    def _signature(self, e: int, m: int) -> tuple[int, int, int, int]:
        """Who blocks element e in mode m: the XOR of the blockers' ids and their number, by arm boxes and
        (when holding) by held-object boxes. (The counts keep two objects at one pose, whose ids cancel,
        apart from none.)"""
        if not m:
            return int(self._sig[2 * e]), int(self._count[2 * e]), 0, 0
        return int(self._sig[2 * e]), int(self._count[2 * e]), int(self._sig[2 * e + 1]), int(self._count[2 * e + 1])

    def _remember(self, elements: np.ndarray, m: int, free: bool) -> None:
        for e in elements.tolist():
            self._memo[(m, e, *self._signature(e, m))] = free
        self._has_memo[elements] = True

    def _recall(self, elements: np.ndarray) -> None:
        """Bring back remembered exact results for these elements, where the same objects block them."""
        el = np.unique(elements[self._has_memo[elements]])
        if not len(el):
            return
        rows = self._invalid.shape[0]
        memo = self._memo
        for e in el.tolist():
            for m in range(rows):
                free = memo.get((m, e, *self._signature(e, m)))
                if free is None:
                    continue
                if free and not self._verified[m, e]:
                    self._verified[m, e] = True
                    self.recalled += 1
                elif not free and not self._invalid[m, e]:
                    self._invalid[m, e] = True
                    self.recalled += 1

    def _place(self, name: str, c: Placed) -> None:
        self._move(name, c)

    def _release(self, name: str) -> None:
        self._move(name, None)

    def blocked_by_box(self, box: np.ndarray) -> _Blocked:
        """Elements whose arm boxes, and whose held-object boxes, meet an axis-aligned box (2, 3).

        The tree gives candidate chunks; their boxes are tested until one meets the box, and a chunk
        whose (element, arm-or-held) is already blocked is skipped (slrs.spite.kernel).
        """
        keys, _, _ = blocked_keys(self.vol, box, self._scratch, out=self._out)
        return _split(keys)

    # -- labels ---------------------------------------------------------------------------------

    @staticmethod
    def _hold_key(h: Held) -> tuple:
        return (h.shape, h.tool_T_object.tobytes())

    def _mode(self, held: bool | Held | None) -> int:
        """0 for the empty arm; else the row of exact results for this way of holding (added on first use)."""
        h = held_or_none(held, self.ws.held)
        if h is None:
            return 0
        key = self._hold_key(h)
        if key not in self._modes:
            self._modes[key] = len(self._modes) + 1
            marks = np.zeros((self._marks.shape[0], self._marks.shape[1] + 1, 2), bool)
            marks[:, :-1] = self._marks
            self._set_marks(marks)
            a = self._static_invalid_held
            self._static_invalid_held = np.vstack([a, np.zeros((1, a.shape[1]), bool)])
        return self._modes[key]

    def _set_marks(self, marks: np.ndarray) -> None:
        """Keep the exact-check marks (elements, modes, 2) [invalid, verified]: `_invalid` and `_verified` are
        (modes, elements) views of it. An element's marks share a cache line, so an update that clears them for
        a few hundred scattered elements (slrs.spite.kernel._clear) touches one line per element, not four."""
        self._marks = marks
        self._invalid = marks[:, :, 0].T
        self._verified = marks[:, :, 1].T

    def _labels(self, held: bool | Held) -> np.ndarray:
        m = self._mode(held)
        blocked = self._arm_count > 0
        if m:
            blocked = blocked | (self._held_count > 0) | (self.vol.held_static == STATIC_UNKNOWN)
        lab = np.where(blocked, UNKNOWN, VALID).astype(np.int8)
        held_invalid = (self._static_invalid_held[m] | (self.vol.held_static == STATIC_HIT)) if m else False
        invalid = self._invalid[m] | held_invalid
        lab[invalid] = INVALID
        return lab

    def edge_labels(self, held: bool | Held = False) -> np.ndarray:
        """(E,) int8 label of every roadmap edge (for carrying an object if `held`: True or how it is held)."""
        return self._labels(held)[: self.E]

    def node_labels(self, held: bool | Held = False) -> np.ndarray:
        """(N,) int8 label of every roadmap node."""
        return self._labels(held)[self.E:]

    # -- queries --------------------------------------------------------------------------------

    def _check_node(self, v: int, what: str) -> int:
        if not isinstance(v, (int, np.integer)) or not 0 <= int(v) < self.N:
            raise SpiteError(f"{what} node {v!r} is not a roadmap node (0..{self.N - 1})")
        return int(v)

    def _costs(self, held: bool | Held, trust_verified: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Search weights (E,), known-free marks (E,) and labels (E,) for the current objects.

        An unknown edge costs (1 + UNKNOWN_PENALTY) x its length, an invalid one is excluded;
        with `trust_verified` an edge exact-checked free since the objects last changed counts as known.
        """
        elab = self._labels(held)[: self.E]
        known = elab == VALID
        if trust_verified:
            known = known | self._verified[self._mode(held)][: self.E]
        w = self._lengths * np.where(known, 1.0, 1.0 + UNKNOWN_PENALTY)
        w[elab == INVALID] = np.inf
        return w, known, elab

    def best_path(self, a: int, b: int, held: bool | Held = False) -> PathEstimate | None:
        """The cheapest roadmap path a -> b, unknown edges costing (1 + UNKNOWN_PENALTY) x their length,
        invalid edges excluded; None if a and b are disconnected without the invalid edges."""
        a, b = self._check_node(a, "start"), self._check_node(b, "goal")
        if a == b:
            return PathEstimate([a], [], 1.0, np.zeros(0, np.int8))
        w, _, elab = self._costs(held, trust_verified=False)
        rm = self.ws.roadmap
        path = rm.shortest_path(a, b, w)
        if path is None:
            return None
        edges = path_edges(rm, path).tolist()
        labels = elab[edges]
        return PathEstimate(path, edges, float(np.mean(labels == VALID)), labels)

    def validate_path(self, a: int, b: int, validator: EdgeValidator, held: bool | Held = False) -> LazyPath:
        """Semi-lazy validation on the shared lazy loop: exact-check (with `validator`, which counts
        the checks) only the edges of the best path that are neither VALID nor already checked free,
        mark failures INVALID, search again, until a path is fully known free or none is left."""
        a, b = self._check_node(a, "start"), self._check_node(b, "goal")
        if a == b:
            return LazyPath([a] if self._node_free(a, held) else None, 0)
        objects = self._object_array()
        known: list[np.ndarray] = []

        def weights() -> np.ndarray:
            w, k, _ = self._costs(held, trust_verified=True)
            known[:] = [k]
            return w

        return lazy_shortest_path(
            self.ws.roadmap, a, b, weights=weights, known_free=lambda: known[0],
            check=lambda edges: validator.edges_free(edges, objects, held),
            record=lambda edges, free: self._mark(edges, free, held),
            search_until_known=True)  # weights follow the marks: search again after they change

    def edges_free(self, edges: np.ndarray | list[int], validator: EdgeValidator, held: bool | Held = False
                   ) -> np.ndarray:
        """bool (K,) for roadmap edge rows among the current objects, semi-lazily: VALID or checked-free
        edges are free and INVALID ones are not without a check; the rest are exact-checked with
        `validator` (which counts them) and the results marked (and remembered)."""
        e = np.asarray(edges, dtype=np.int64).reshape(-1)
        if len(e) and (e.min() < 0 or e.max() >= self.E):
            raise SpiteError(f"edge rows must be in 0..{self.E - 1}, got {e.tolist()}")
        lab = self._labels(held)[: self.E][e]
        out = (lab == VALID) | self._verified[self._mode(held)][e]
        ask = np.nonzero(~out & (lab != INVALID))[0]
        if len(ask):
            free = validator.edges_free(e[ask], self._object_array(), held)
            self._mark(e[ask], free, held)
            out[ask] = free
        return out

    def _object_array(self) -> list[Placed]:
        """The current objects, for exact checks (each with its shape at its pose)."""
        return list(self._objects.values())

    def _node_free(self, v: int, held: bool | Held) -> bool:
        if self._labels(held)[self.E + v] == VALID:
            return True
        h = held_or_none(held, self.ws.held)
        return bool(self.ws.motion.configs_clear(self.ws.roadmap.nodes[v][None], self._object_array(), h,
                                                 check_self=h is not None, check_static=h is not None)[0])

    def _mark(self, edges: np.ndarray, free: np.ndarray, held: bool | Held) -> None:
        m = self._mode(held)
        ok, bad = edges[free], edges[~free]
        self._verified[m][ok] = True
        met = (self._arm_count[edges] > 0) | ((self._held_count[edges] > 0) if m else False)  # by some object
        by_object = met[~free]
        self._invalid[m][bad[by_object]] = True
        self._remember(ok[met[free]], m, True)
        self._remember(bad[by_object], m, False)
        if m:
            # Held object against a static obstacle or the arm: no object move can fix it.
            self._static_invalid_held[m][bad[~by_object]] = True
        else:
            self._invalid[m][bad[~by_object]] = True
