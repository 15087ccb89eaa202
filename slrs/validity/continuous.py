"""Continuous-time checks of straight joint-space motions: free along the whole segment, with a safety margin.

A motion q(t) = qa + t (qb - qa), 0 <= t <= 1, is free when every configuration on it,
not only sampled ones, keeps `margin` metres from the shelf and the movable objects
and does not touch the arm itself. Conservative advancement decides it:

- the segment starts as samples at the joint resolution, sample i answering for
  the interval [t_i - rho, t_i + rho] around it (rho = half the spacing);
- at a sample, slrs.validity.sweep bounds how far any point of every part (each
  link body, and a held object) can move within rho; a cheap oriented-box test
  clears every (part, obstacle) pair whose boxes are farther apart than that bound
  plus the margin, and fcl's distance query measures the pairs it cannot clear;
- a sample closer than the margin (or touching, for self-contact) makes the motion
  not free; a sample whose measured clearance covers only part of its interval
  answers for what it covers, and the rest is sampled again (as densely as that
  sample's clearance suggests), until everything is covered, or a piece shorter than FLOOR
  radians (or more than MAX_SAMPLES samples per segment) is still uncovered,
  which counts as not free.

So `segments_free` answering True is a proof (up to fcl's distance tolerance,
DIST_TOL) that the whole motion keeps the margin; the resolution only decides how
much work it takes. A held object may rest on its support, and the gripper reaches down
to it: against the statics named in `supports` they keep no margin, only non-contact.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import fcl
import numpy as np

from slrs.geometry.fcl_objects import fcl_transform
from slrs.geometry.obb import obbs_overlap
from slrs.geometry.shapes import Placed
from slrs.validity.collision import CollisionChecker, Held, Objects
from slrs.validity.interpolation import edge_steps
from slrs.validity.pieces import Piece, body_pieces
from slrs.validity.sweep import (
    Parts,
    axis_distances,
    certified_step,
    robot_parts,
    step_bound_terms,
    tail_sums,
    velocity_bound,
)

DIST_TOL = 1e-6  # m taken off every fcl distance (its GJK tolerance), so a measured gap is never overstated
SLIVER = 1e-12  # of a segment's t: an uncovered piece this narrow is float rounding, not a gap
STRAIGHT_TOL = 1e-12  # rad: waypoints this close to a straight line through their neighbours are on it
FLOOR = 1e-6  # rad: a sample that certifies a step this short counts as a collision
MAX_SAMPLES = 4096  # samples per segment; a segment needing more counts as not free (bounded work)
BATCH = 20_000  # configurations evaluated per batch (bounds memory)
SPLIT = 16  # at most this many new samples per uncovered interval and round
# Ask the body's mesh when its convex pieces leave room for less than this share of the motion a sample answers
# for: a hull a hair outside the margin would otherwise certify ever shorter steps until FLOOR (not free), while
# the mesh itself keeps ample room.
MESH_SHARE = 0.5


@dataclass(frozen=True)
class Obstacle:
    """Something the arm must not touch, posed in the world: its axis-aligned bounds and its own fcl object."""

    name: str
    aabb: np.ndarray  # (2, 3)
    obj: fcl.CollisionObject
    static: bool  # a static obstacle (the shelf...); False: a movable object


def obstacles_of(checker: CollisionChecker, objects: Objects = None, check_static: bool = True) -> list[Obstacle]:
    """The checker's static obstacles (if check_static) and the movable objects, each with its own posed fcl object."""
    out = []
    if check_static:
        out += [Obstacle(ob.name, checker.static_aabbs[i], checker.static_objects[i], True)
                for i, ob in enumerate(checker.statics)]
    for i, o in enumerate(checker.placed(objects)):
        out.append(Obstacle(o.name or f"object {i}", o.aabb(), o.collision_object(), False))
    return out


def held_geometry(checker: CollisionChecker, held: Held) -> tuple:
    """A held object's fcl object, where its geometry sits in the object frame (4x4), and its enclosing box in
    the object frame: centre (3,), rotation (3, 3), half extents (3,)."""
    c, R, h = held.shape.local_box()
    G = held.shape.geometry_pose(np.eye(4))
    return (checker.held_object(held), np.asarray(G, float), np.asarray(c, float), np.asarray(R, float),
            np.asarray(h, float))


def straight_runs(path: np.ndarray, tol: float = STRAIGHT_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Maximal runs of a waypoint path (W >= 2, dof) moving forward along one straight line: (first, last)
    waypoint index of each run, covering the path in order.

    A waypoint joins a run when it lies within `tol` radians (every joint) of the line of the run's first
    step, beyond the run's previous waypoint; a path densified along straight edges (motion.dense_path)
    is one run per edge. The straight motion between a run's ends passes within `tol` of its waypoints.
    """
    W = len(path)
    first, last = [0], []
    a, u, uu, t_prev = 0, path[1] - path[0], float((path[1] - path[0]) @ (path[1] - path[0])), 1.0
    for i in range(2, W):
        v = path[i] - path[a]
        t = float(v @ u) / uu if uu > 0 else 0.0
        if uu > 0 and t > t_prev and float(np.max(np.abs(v - t * u))) <= tol:
            t_prev = t
            continue
        last.append(i - 1)
        first.append(i - 1)
        a, u = i - 1, path[i] - path[i - 1]
        uu, t_prev = float(u @ u), 1.0
    last.append(W - 1)
    return np.array(first), np.array(last)


@dataclass
class CheckStats:
    """What continuous checking cost: segments asked about, configurations evaluated, fcl distance calls."""

    segments: int = 0
    samples: int = 0
    refined: int = 0  # samples added beyond the initial ones at the resolution
    distance_queries: int = 0
    mesh_queries: int = 0  # of those, against a body's full mesh (a piece came within or near the margin)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class _Parts(Parts):
    """The rigid parts checked (the arm's bodies, then optionally the held object) with the fcl geometry the
    checker measures: each part's exact object and its convex pieces, flattened (piece q belongs to part
    piece_part[q])."""

    objs: list  # (P,) fcl objects of the exact geometry (meshes; the held primitive)
    exact: np.ndarray  # (P,) the pieces are the exact geometry
    piece_part: np.ndarray  # (Q,)
    piece_obj: list  # (Q,)
    piece_centre: np.ndarray  # (Q, 3)
    piece_rot: np.ndarray  # (Q, 3, 3)
    piece_half: np.ndarray  # (Q, 3)

    def pieces_of(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For parts p (H,): the pieces of each, flattened (piece index, position in p)."""
        first = np.searchsorted(self.piece_part, np.arange(self.count + 1))
        counts = (first[1:] - first[:-1])[p]
        owner = np.repeat(np.arange(len(p)), counts)
        start = np.repeat(first[p], counts)
        within = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
        return start + within, owner


@dataclass
class _Env:
    """One query's obstacles and pairs: per obstacle the margin each part keeps, and the part pairs to keep apart."""

    obstacles: list[Obstacle]
    margins: np.ndarray  # (O, P)
    active: np.ndarray  # (P,) bool: parts checked against the obstacles
    pairs: np.ndarray  # (K, 2) part pairs (self-collision, held vs arm), the first on the earlier frame


@dataclass
class _Bounds:
    """Two displacement bounds per sample, (A, B) each (n, dof+1, P): a point of part p moves at most
    A s + B s^2 seen from frame f during a step s; the smaller bound (larger certified step) is used."""

    A1: np.ndarray
    B1: np.ndarray
    A2: np.ndarray
    B2: np.ndarray

    def need(self, rho: np.ndarray, f: np.ndarray | int, p: np.ndarray | slice) -> np.ndarray:
        """(n, len(p)) displacement bound over a step rho (n,), relative to frame(s) f."""
        r = rho[:, None]
        one = self.A1[:, f, p] * r + self.B1[:, f, p] * r * r
        two = self.A2[:, f, p] * r + self.B2[:, f, p] * r * r
        return np.minimum(one, two)

    def step(self, i: np.ndarray, f: np.ndarray, p: np.ndarray, room: np.ndarray) -> np.ndarray:
        """Certified step of sample i for part p relative to frame f, given the room to the margin."""
        return np.maximum(certified_step(self.A1[i, f, p], self.B1[i, f, p], room),
                          certified_step(self.A2[i, f, p], self.B2[i, f, p], room))


def _scatter(x: np.ndarray, cols: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """x (n, f, len(cols)) placed in the columns `cols` of zeros (n, f, P)."""
    out = np.zeros(shape)
    out[:, :, cols] = x
    return out


def _initial_samples(steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first samples of segments cut into `steps` (E,) equal steps: segment (n,), t (n,) and the
    half-width rho (n,) of the interval each answers for."""
    owner = np.repeat(np.arange(len(steps)), steps + 1)
    first = np.concatenate([[0], np.cumsum(steps + 1)[:-1]])
    t = (np.arange(len(owner)) - first[owner]) / steps[owner]
    return owner, t, 0.5 / steps[owner]


def _screen_need(delta: np.ndarray, rho: np.ndarray, parts: _Parts) -> np.ndarray:
    """(n, P) how far any point of each part can move within rho (in t) of a sample on a segment with joint
    motion delta (n, dof), from the parts' reach alone: |delta| . reach, with its second order."""
    d = np.abs(delta)
    return (d @ parts.reach) * rho[:, None] * (1.0 + 0.5 * d.sum(axis=1) * rho)[:, None]


class MotionChecker:
    """Continuous-time validity of straight joint-space motions for one robot and shelf, with a safety margin.

    Wraps a CollisionChecker (its fcl objects, shelf, self-collision pairs and gripper links).
    `stats` counts the work; `checks` is the number of segments checked so far.
    """

    def __init__(self, checker: CollisionChecker, margin: float = 0.0, supports: tuple[str, ...] | list[str] = (),
                 resolution: float = 0.05) -> None:
        if not (np.isfinite(margin) and margin >= 0):
            raise ValueError(f"safety margin must be a finite distance >= 0, got {margin!r}")
        if not (np.isfinite(resolution) and resolution > 0):
            raise ValueError(f"resolution must be a positive number of radians, got {resolution!r}")
        self.checker = checker
        self.robot = checker.robot
        self.margin = float(margin)
        self.supports = frozenset(supports)
        self.resolution = float(resolution)
        self.stats = CheckStats()
        # Answers that never change, kept by their users (EdgeValidator): per way of holding, per roadmap
        # edge, the held object against the statics and the arm.
        self.static_results: dict[tuple | None, np.ndarray] = {}
        self.sweep_cache: dict[tuple, dict[int, tuple[np.ndarray, np.ndarray]]] = {}  # sweep boxes per edge
        self._pieces = [body_pieces(self.robot, b) for b in self.robot.bodies]
        self._parts_cache: dict[tuple | None, _Parts] = {}

    def as_placed(self, objects: Objects) -> list[Placed]:
        """The objects argument of every query, as placed shapes."""
        return self.checker.placed(objects)

    @property
    def checks(self) -> int:
        """Segments checked so far."""
        return self.stats.segments

    # -- set-up per query --------------------------------------------------------------------

    def _parts(self, held: Held | None) -> _Parts:
        key = None if held is None else (held.shape, held.tool_T_object.tobytes())
        if key in self._parts_cache:
            return self._parts_cache[key]
        robot, ch = self.robot, self.checker
        objs = list(ch.body_objects)
        exact = [ex for _, ex in self._pieces]
        pieces = [(k, pc) for k, (pcs, _) in enumerate(self._pieces) for pc in pcs]
        box = None
        if held is not None:
            tool = robot.link_index(robot.tool_link)
            obj, G, c, Rb, h = held_geometry(ch, held)
            # The part frame is where the fcl geometry sits; its box moved into that frame.
            Gi = np.linalg.inv(G)
            c = Gi[:3, :3] @ c + Gi[:3, 3]
            Rb = Gi[:3, :3] @ Rb
            box = (robot.link_offset[tool] @ held.tool_T_object @ G, c, Rb, h)
            objs.append(obj)
            exact.append(True)
            pieces.append((len(robot.bodies), Piece(obj, c, Rb, h)))
        arm = robot_parts(robot, None, box)
        parts = _Parts(arm.frame, arm.offset, arm.centre, arm.rot, arm.half, arm.reach, arm.body, arm.held,
                       objs, np.array(exact),
                       np.array([k for k, _ in pieces]), [pc.obj for _, pc in pieces],
                       np.stack([pc.centre for _, pc in pieces]), np.stack([pc.rot for _, pc in pieces]),
                       np.stack([pc.half for _, pc in pieces]))
        self._parts_cache[key] = parts
        return parts

    def _env(self, parts: _Parts, objects: Objects, check_self: bool, check_static: bool,
             held_only: bool = False) -> _Env:
        obstacles = obstacles_of(self.checker, objects, check_static)
        active = np.ones(parts.count, dtype=bool)
        if held_only and parts.held is not None:
            active[:] = False
            active[parts.held] = True
        margins = np.full((len(obstacles), parts.count), self.margin)
        # What grasps may rest on or reach down to the surfaces objects stand on: the held object and the
        # gripper keep no margin from those, only non-contact (a short object's grasp is close to its board).
        gripper = np.nonzero(self.checker.held_excluded)[0]
        for i, ob in enumerate(obstacles):
            if ob.static and ob.name in self.supports:
                margins[i, gripper] = 0.0
                if parts.held is not None:
                    margins[i, parts.held] = 0.0
        pairs = [tuple(int(x) for x in p) for p in self.checker.self_pairs] if check_self and not held_only else []
        if check_self and parts.held is not None:
            pairs += [(int(k), parts.held) for k in np.nonzero(~self.checker.held_excluded)[0]]
        pairs = [(a, b) if parts.frame[a] <= parts.frame[b] else (b, a) for a, b in pairs]
        return _Env(obstacles, margins, active, np.array(pairs, dtype=int).reshape(-1, 2))

    # -- queries ------------------------------------------------------------------------------

    def segments_free(self, Qa: np.ndarray, Qb: np.ndarray, objects: Objects = None,
                      held: Held | None = None, check_self: bool = True, check_static: bool = True,
                      resolution: float | None = None, held_only: bool = False,
                      which: np.ndarray | None = None) -> np.ndarray:
        """Which straight motions Qa[i] -> Qb[i] (E, dof) keep the margin at every instant: bool (E,).

        objects: the movable objects (placed shapes, or (M, 3) centres of the checker's default shape);
        held: an object in the gripper (checked against everything but the gripper links);
        check_self / check_static: include self-contact and the statics. `held_only` (with `held`):
        check only the held object (against the obstacles and the arm), for motions whose empty arm is
        already known free (roadmap edges). `which` (E,): check segment i against objects[which[i]] only
        (many (segment, object) questions in one batch; needs check_static=False, self-contact as asked).
        `resolution` (default: the checker's) is the initial sample spacing only, never the answer.
        """
        Qa = np.atleast_2d(np.asarray(Qa, dtype=float))
        Qb = np.atleast_2d(np.asarray(Qb, dtype=float))
        E = len(Qa)
        ok = np.ones(E, dtype=bool)
        if E == 0:
            return ok
        self.stats.segments += E
        parts = self._parts(held)
        env = self._env(parts, objects, check_self, check_static, held_only)
        if which is not None:
            which = np.asarray(which, dtype=np.int64).reshape(-1)
            if check_static or len(which) != E or (E and not 0 <= which.min() <= which.max() < len(env.obstacles)):
                raise ValueError("which: one object index per segment, without the statics")
        res = self.resolution if resolution is None else float(resolution)
        steps = edge_steps(Qa, Qb, res)
        cum = np.cumsum(steps + 1)
        lo = 0
        while lo < E:
            base = cum[lo] - (steps[lo] + 1)
            hi = max(int(np.searchsorted(cum, base + BATCH, side="right")), lo + 1)
            ok[lo:hi] = self._segments(Qa[lo:hi], Qb[lo:hi], steps[lo:hi], parts, env,
                                       None if which is None else which[lo:hi])
            lo = hi
        return ok

    def path_free(self, path: np.ndarray, objects: Objects = None, held: Held | None = None,
                  check_self: bool = True, check_static: bool = True) -> bool:
        """Is the waypoint path (W, dof) free along every straight segment (one waypoint: at that configuration)?"""
        return bool(self.path_segments_free(path, objects, held, check_self, check_static).all())

    def path_segments_free(self, path: np.ndarray, objects: Objects = None, held: Held | None = None,
                           check_self: bool = True, check_static: bool = True) -> np.ndarray:
        """Per straight segment of a waypoint path (W, dof): bool (W - 1,), or (1,) for a single waypoint.

        Waypoints on one straight line (a densified roadmap edge) are checked as one motion: the same
        motion, and the checker places its own samples along it.
        """
        path = np.atleast_2d(np.asarray(path, dtype=float))
        if len(path) == 1:
            return self.configs_clear(path, objects, held, check_self, check_static)
        first, last = straight_runs(path)
        free = self.segments_free(path[first], path[last], objects, held, check_self, check_static)
        return np.repeat(free, last - first)

    def configs_clear(self, Q: np.ndarray, objects: Objects = None, held: Held | None = None,
                      check_self: bool = True, check_static: bool = True) -> np.ndarray:
        """Which configurations (N, dof) keep the margin (and touch nothing): bool (N,)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        parts = self._parts(held)
        env = self._env(parts, objects, check_self, check_static)
        out = np.ones(len(Q), dtype=bool)
        for s in range(0, len(Q), BATCH):
            q = Q[s:s + BATCH]
            _, blocked = self._evaluate(q, np.zeros_like(q), np.zeros(len(q)), parts, env)
            out[s:s + BATCH] = ~blocked
        return out

    # -- the advancement ------------------------------------------------------------------------

    def _segments(self, Qa: np.ndarray, Qb: np.ndarray, steps: np.ndarray, parts: _Parts, env: _Env,
                  which: np.ndarray | None = None) -> np.ndarray:
        E = len(Qa)
        ok = np.ones(E, dtype=bool)
        delta = Qb - Qa
        span = np.max(np.abs(delta), axis=1)
        owner, t, rho = _initial_samples(steps)
        used = steps + 1
        initial = True
        while len(owner):
            s = np.empty(len(owner))
            blocked = np.empty(len(owner), dtype=bool)
            for b in range(0, len(owner), BATCH):
                sl = slice(b, b + BATCH)
                o = owner[sl]
                Q = Qa[o] + t[sl, None] * delta[o]
                s[sl], blocked[sl] = self._evaluate(Q, delta[o], rho[sl], parts, env,
                                                    None if which is None else which[o])
            self.stats.samples += len(owner)
            if not initial:
                self.stats.refined += len(owner)
            initial = False
            ok[owner[blocked]] = False
            short = (s < rho) & ok[owner]
            if not short.any():
                break
            o, ts, ss, rs = owner[short], t[short], s[short], rho[short]
            # The uncovered pieces left and right of each short sample, clipped to the segment, each
            # resampled as densely as the sample's own clearance suggests (the gap is similar nearby).
            lo = np.concatenate([np.maximum(ts - rs, 0.0), ts + ss])
            hi = np.concatenate([ts - ss, np.minimum(ts + rs, 1.0)])
            o = np.concatenate([o, o])
            ss = np.concatenate([ss, ss])
            # Slivers narrower than SLIVER (in t) are rounding in the certified steps, not gaps: any point moves
            # less than SLIVER * span * reach (< 1e-11 m) across one, well inside the DIST_TOL already taken off.
            keep = hi > lo + SLIVER
            lo, hi, o, ss = lo[keep], hi[keep], o[keep], ss[keep]
            k = np.clip(np.ceil((hi - lo) / np.maximum(2.0 * ss, 1e-300)), 1, SPLIT).astype(int)
            piece = np.repeat(np.arange(len(k)), k)
            j = np.arange(len(piece)) - np.repeat(np.cumsum(k) - k, k)
            width = (hi - lo) / k
            rho_new = (width / 2.0)[piece]
            t_new = lo[piece] + (j + 0.5) * width[piece]
            o = o[piece]
            # A sample that certifies less than FLOOR radians is at the margin (or touching): not free. (A narrow
            # leftover of a sample that certified most of its interval is not: one more sample covers it.)
            ok[o[ss[piece] * span[o] < FLOOR]] = False
            used += np.bincount(o, minlength=E)
            ok[used > MAX_SAMPLES] = False
            live = ok[o]
            owner, t, rho = o[live], t_new[live], rho_new[live]
        return ok

    def _kinematics(self, Q: np.ndarray, parts: _Parts) -> tuple[np.ndarray, ...]:
        """FK frames (n, dof+1, 4, 4), and per part its pose (P, n, 4, 4), box centre (P, n, 3) and rotation."""
        n, P = len(Q), parts.count
        F = self.robot.frames(Q)
        T = np.empty((P, n, 4, 4))
        C = np.empty((P, n, 3))
        R = np.empty((P, n, 3, 3))
        for p in range(P):
            Fp = np.ascontiguousarray(F[:, parts.frame[p]])
            T[p] = (Fp.reshape(n * 4, 4) @ parts.offset[p]).reshape(n, 4, 4)
            rot = np.ascontiguousarray(T[p, :, :3, :3]).reshape(n * 3, 3)
            C[p] = (rot @ parts.centre[p]).reshape(n, 3) + T[p, :, :3, 3]
            R[p] = (rot @ parts.rot[p]).reshape(n, 3, 3)
        return F, T, C, R

    def sweep_boxes(self, Qa: np.ndarray, Qb: np.ndarray, held: Held | None = None,
                    held_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned boxes that contain the whole motion of every straight segment Qa[i] -> Qb[i]: boxes
        (K, 2, 3) and the segment of each (K,).

        They are the boxes segments_free screens its first samples with (each part's box at a sample,
        grown by how far it can move within the sample's interval), so an obstacle whose box, grown by
        the margin, meets none of a segment's boxes leaves that segment free: callers that meet the same
        segments again and again (EdgeValidator) keep these and skip the check. With `held_only`, only
        the held object's boxes.
        """
        Qa = np.atleast_2d(np.asarray(Qa, dtype=float))
        Qb = np.atleast_2d(np.asarray(Qb, dtype=float))
        parts = self._parts(held)
        use = np.arange(parts.count) if not (held_only and parts.held is not None) else np.array([parts.held])
        steps = edge_steps(Qa, Qb, self.resolution)
        owner, t, rho = _initial_samples(steps)
        delta = (Qb - Qa)[owner]
        boxes, owners = [], []
        for b in range(0, len(owner), BATCH):
            sl = slice(b, b + BATCH)
            _, _, C, R = self._kinematics(Qa[owner[sl]] + t[sl, None] * delta[sl], parts)
            need = _screen_need(delta[sl], rho[sl], parts)[:, use]  # (n, U)
            ext = (np.abs(R[use].transpose(1, 0, 2, 3)) @ parts.half[use][None, :, :, None])[..., 0] + need[..., None]
            ctr = C[use].transpose(1, 0, 2)
            boxes.append(np.stack([ctr - ext, ctr + ext], axis=2).reshape(-1, 2, 3))
            owners.append(np.repeat(owner[sl], len(use)))
        return np.concatenate(boxes), np.concatenate(owners)

    def _evaluate(self, Q: np.ndarray, delta: np.ndarray, rho: np.ndarray, parts: _Parts,
                  env: _Env, which: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """At configurations Q (n, dof) on segments with joint motion delta (n, dof): the certified radius
        (in the segment's t, at most rho) and whether the configuration itself violates the margin."""
        robot = self.robot
        n = len(Q)
        F, T, C, R = self._kinematics(Q, parts)
        s = rho.astype(float).copy()
        blocked = np.zeros(n, dtype=bool)
        act, near, close = self._screen(C, R, parts, env, delta, rho, which)
        if len(act) == 0:
            return s, blocked
        F, T, C, R, delta, rho = F[act], T[:, act], C[:, act], R[:, act], delta[act], rho[act]
        # Bounds only for the parts the screen could not clear (and every part of a pair that may touch),
        # and seen from the world only unless pairs need the frames along the chain.
        pairs = env.pairs[close.any(axis=0)]
        use = np.nonzero(near.any(axis=0) | np.isin(np.arange(parts.count), pairs))[0]
        nf = robot.dof + 1 if len(pairs) else 1
        r = axis_distances(F, C[use], R[use], parts.frame[use], parts.half[use], robot.joint_axes,
                           robot.joint_prismatic)
        a, b = step_bound_terms(delta, r, parts.reach[:, use])
        A2, B2 = velocity_bound(F, C[use], R[use], parts.frame[use], parts.half[use], robot.joint_axes,
                                robot.joint_prismatic, delta, parts.reach[:, use], observers=nf)
        full = (len(act), nf, parts.count)
        bounds = _Bounds(*(_scatter(x[:, :nf], use, full) for x in (tail_sums(a), tail_sums(b), A2, B2)))
        sub_blocked = np.zeros(len(act), dtype=bool)
        shrink: list[tuple[np.ndarray, ...]] = []  # (sample, frame, part, room) to certify steps from
        if len(env.obstacles) and near.any():
            self._obstacles(T, C, R, parts, env, bounds.need(rho, 0, slice(None)), near, sub_blocked, shrink,
                            None if which is None else which[act])
        if len(pairs):
            self._pairs(T, C, R, parts, pairs, bounds, rho, sub_blocked, shrink)
        blocked[act] = sub_blocked
        if shrink:
            si, fr, pt, room = (np.concatenate(x) for x in zip(*shrink))
            live = ~sub_blocked[si]
            np.minimum.at(s, act[si[live]], bounds.step(si[live], fr[live].astype(int), pt[live].astype(int),
                                                         room[live]))
        return s, blocked

    def _screen(self, C: np.ndarray, R: np.ndarray, parts: _Parts, env: _Env, delta: np.ndarray,
                rho: np.ndarray, which: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples where some part may come within its margin of an obstacle (or another part) within rho,
        by a bound that needs no per-sample kinematics: |delta| . reach per part (and its second order).

        Returns those samples (m,), which parts of each may come near an obstacle (m, P) and which pairs
        may come into contact (m, K); the others are clear for the whole interval by this bound.
        """
        n, P = len(C[0]), parts.count
        need = _screen_need(delta, rho, parts)
        Rn = np.abs(R.transpose(1, 0, 2, 3))  # (n, P, 3, 3)
        ext0 = (Rn @ parts.half[None, :, :, None])[..., 0]  # (n, P, 3) plain box extents
        ctr = C.transpose(1, 0, 2)
        near = np.zeros((n, P), dtype=bool)
        close = np.zeros((n, len(env.pairs)), dtype=bool)
        if len(env.obstacles):
            on = env.active
            grow = need[:, on] + env.margins.max(axis=0)[None, on]
            lo, hi = ctr[:, on] - ext0[:, on] - grow[..., None], ctr[:, on] + ext0[:, on] + grow[..., None]
            if which is not None:  # each sample against its own obstacle only
                box = np.stack([ob.aabb for ob in env.obstacles])[which]  # (n, 2, 3)
                hit = np.all((lo <= box[:, None, 1]) & (hi >= box[:, None, 0]), axis=2)
            else:
                hit = np.zeros((n, int(on.sum())), dtype=bool)
                for ob in env.obstacles:
                    hit |= np.all((lo <= ob.aabb[1]) & (hi >= ob.aabb[0]), axis=2)
            near[:, on] = hit
        if len(env.pairs):
            a, b = env.pairs[:, 0], env.pairs[:, 1]
            g = (need[:, a] + need[:, b])[..., None]  # (n, K, 1): both parts may move
            lo, hi = ctr - ext0, ctr + ext0
            close = np.all((lo[:, a] - g <= hi[:, b]) & (hi[:, a] + g >= lo[:, b]), axis=2)
        act = np.nonzero(near.any(axis=1) | close.any(axis=1))[0]
        return act, near[act], close[act]

    def _obstacles(self, T: np.ndarray, C: np.ndarray, R: np.ndarray, parts: _Parts, env: _Env, need: np.ndarray,
                   near: np.ndarray, blocked: np.ndarray, shrink: list, which: np.ndarray | None = None) -> None:
        """Parts against the shelf and the objects, each keeping its margin: boxes first, then pieces, then fcl.

        All (obstacle, sample, part) triples at once: world extents, then the separating-axis test of the
        grown part box, then of each grown piece box, and fcl only for the pieces left.
        """
        boxes = np.stack([ob.aabb for ob in env.obstacles])  # (O, 2, 3)
        grown = parts.half[None] + (need + env.margins.max(axis=0)[None])[:, :, None]  # (n, P, 3)
        ext = (np.abs(R.transpose(1, 0, 2, 3)) @ grown[..., None])[..., 0]
        ctr = C.transpose(1, 0, 2)
        lo, hi = ctr - ext, ctr + ext
        cand = np.all((lo[None] <= boxes[:, None, None, 1]) & (hi[None] >= boxes[:, None, None, 0]), axis=3)
        cand &= ~blocked[None, :, None] & near[None]
        if which is not None:
            cand &= (which[None, :] == np.arange(len(boxes))[:, None])[:, :, None]
        oo, ii, pp = np.nonzero(cand)
        if len(oo) == 0:
            return
        m = env.margins[oo, pp]
        clear = need[ii, pp] + m
        bc, bh = (boxes[oo, 0] + boxes[oo, 1]) / 2.0, (boxes[oo, 1] - boxes[oo, 0]) / 2.0
        eye = np.broadcast_to(np.eye(3), (len(oo), 3, 3))
        hit = obbs_overlap(C[pp, ii], R[pp, ii], parts.half[pp] + clear[:, None], bc, eye, bh)
        oo, ii, pp, m, clear, bc, bh = oo[hit], ii[hit], pp[hit], m[hit], clear[hit], bc[hit], bh[hit]
        if len(oo) == 0:
            return
        q, h = parts.pieces_of(pp)
        Tq = T[pp[h], ii[h]]
        cq = np.einsum("nij,nj->ni", Tq[:, :3, :3], parts.piece_centre[q]) + Tq[:, :3, 3]
        rq = Tq[:, :3, :3] @ parts.piece_rot[q]
        near = obbs_overlap(cq, rq, parts.piece_half[q] + clear[h][:, None], bc[h],
                            np.broadcast_to(np.eye(3), (len(q), 3, 3)), bh[h])
        dmin = np.full(len(oo), np.inf)
        obstacles = env.obstacles
        for k in np.nonzero(near)[0]:
            j = h[k]
            if blocked[ii[j]]:
                continue
            d = self._distance(parts.piece_obj[q[k]], Tq[k], obstacles[oo[j]].obj)
            dmin[j] = min(dmin[j], d)
            if d <= m[j] and parts.exact[pp[j]]:
                blocked[ii[j]] = True
        close = np.isfinite(dmin) & ~blocked[ii]
        tight = dmin <= m + MESH_SHARE * (clear - m)
        for j in np.nonzero(close & tight & ~parts.exact[pp])[0]:
            if blocked[ii[j]]:
                continue
            # A piece within (or barely outside) the margin: the body's own mesh decides.
            self.stats.mesh_queries += 1
            dmin[j] = self._distance(parts.objs[pp[j]], T[pp[j], ii[j]], obstacles[oo[j]].obj)
            if dmin[j] <= m[j]:
                blocked[ii[j]] = True
        close &= ~blocked[ii] & (dmin < clear)
        if close.any():
            shrink.append((ii[close], np.zeros(int(close.sum()), int), pp[close], dmin[close] - m[close]))

    def _pairs(self, T: np.ndarray, C: np.ndarray, R: np.ndarray, parts: _Parts, pairs: np.ndarray,
               bounds: _Bounds, rho: np.ndarray, blocked: np.ndarray, shrink: list) -> None:
        """Self-contact (and held object vs arm): no margin, only non-contact. Seen from the first part's
        frame that part holds still and only the joints after it move the second, which bounds the gap's change."""
        a, b = pairs[:, 0], pairs[:, 1]
        f = parts.frame[a]
        clear = bounds.need(rho, f, b)  # (n, K)
        ext = (np.abs(R) @ parts.half[:, None, :, None])[..., 0]  # (P, n, 3)
        lo, hi = C - ext, C + ext
        g = clear.T[..., None]
        cand = np.all((lo[a] - g <= hi[b]) & (hi[a] + g >= lo[b]), axis=2).T & ~blocked[:, None]  # (n, K)
        ii, kk = np.nonzero(cand)
        if len(ii) == 0:
            return
        pa, pb = a[kk], b[kk]
        hit = obbs_overlap(C[pa, ii], R[pa, ii], parts.half[pa] + clear[ii, kk][:, None],
                           C[pb, ii], R[pb, ii], parts.half[pb])
        ii, kk, pa, pb = ii[hit], kk[hit], pa[hit], pb[hit]
        if len(ii) == 0:
            return
        # Piece pairs of each candidate: pieces of the first part x pieces of the second.
        qa, ha = parts.pieces_of(pa)
        qb_all, hb = parts.pieces_of(pb)
        nb = np.bincount(hb, minlength=len(ii))
        sa = np.repeat(qa, nb[ha])  # each piece of the first part, once per piece of the second
        owner = np.repeat(ha, nb[ha])
        first_b = np.concatenate([[0], np.cumsum(nb)[:-1]])
        within = np.arange(len(sa)) - np.repeat(np.cumsum(nb[ha]) - nb[ha], nb[ha])
        sb = qb_all[first_b[owner] + within]
        Ta, Tb = T[pa[owner], ii[owner]], T[pb[owner], ii[owner]]
        ca = np.einsum("nij,nj->ni", Ta[:, :3, :3], parts.piece_centre[sa]) + Ta[:, :3, 3]
        cb = np.einsum("nij,nj->ni", Tb[:, :3, :3], parts.piece_centre[sb]) + Tb[:, :3, 3]
        grown = parts.piece_half[sa] + clear[ii, kk][owner][:, None]
        near = obbs_overlap(ca, Ta[:, :3, :3] @ parts.piece_rot[sa], grown,
                            cb, Tb[:, :3, :3] @ parts.piece_rot[sb], parts.piece_half[sb])
        dmin = np.full(len(ii), np.inf)
        for k in np.nonzero(near)[0]:
            j = owner[k]
            if blocked[ii[j]]:
                continue
            ob = parts.piece_obj[sb[k]]
            ob.setTransform(fcl_transform(Tb[k]))
            d = self._distance(parts.piece_obj[sa[k]], Ta[k], ob)
            dmin[j] = min(dmin[j], d)
            if d <= 0.0 and parts.exact[pa[j]] and parts.exact[pb[j]]:
                blocked[ii[j]] = True
        close = np.isfinite(dmin) & ~blocked[ii]
        tight = dmin <= MESH_SHARE * clear[ii, kk]
        for j in np.nonzero(close & tight & ~(parts.exact[pa] & parts.exact[pb]))[0]:
            if blocked[ii[j]]:
                continue
            self.stats.mesh_queries += 1
            i = ii[j]
            other = parts.objs[pb[j]]
            other.setTransform(fcl_transform(T[pb[j], i]))
            dmin[j] = self._distance(parts.objs[pa[j]], T[pa[j], i], other)
            if dmin[j] <= 0.0:
                blocked[i] = True
        close &= ~blocked[ii] & (dmin < clear[ii, kk])
        if close.any():
            shrink.append((ii[close], f[kk[close]], pb[close], dmin[close]))

    def _distance(self, part: fcl.CollisionObject, T: np.ndarray, other: fcl.CollisionObject) -> float:
        """fcl distance of a part posed at T to another (posed) object, less DIST_TOL; negative when touching."""
        part.setTransform(fcl_transform(T))
        self.stats.distance_queries += 1
        d = fcl.distance(part, other, fcl.DistanceRequest(), fcl.DistanceResult())
        return -1.0 if d < 0 else d - DIST_TOL
