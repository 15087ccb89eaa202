"""Motion post-processing: shorter, smoother arm motions for a validated plan, each piece proven free.

A roadmap motion follows the PRM's nodes, so it zig-zags. For every motion of a plan this pass

1. shortcuts it: a greedy pass joins each waypoint to the farthest later one it sees by a straight segment;
   random shortcuts (two points anywhere on the path, joined straight) cut what is left, a batch at a time,
   keeping the best non-overlapping ones; partial shortcuts then straighten a random subset of the joints
   between two random points (the others keep their course), which shortens a path that wraps round an
   obstacle in some joints only; a last greedy pass and a few random batches tidy the vertices up;
2. smooths it by corner cutting (Chaikin's scheme: every corner replaced by the chord between the points a
   quarter of the way along its two segments; repeated, its limit is a quadratic B-spline); a corner whose
   quarter-way chord is not proven free tries ever smaller cuts, and keeps its corner if none is free, so the
   result is never longer than the shortcut path. Corners are cut until they turn less than SMOOTH_TURN,
   so that a timed trajectory need not stop at them (slrs.rearrange.timing);
3. re-checks the whole plan (`verify_actions`) before it is reported.

Every new straight segment is checked by the workspace's continuous-time checker (`ws.motion`, with its
safety margin), against the objects as they stand during that motion and holding the carried object, before
it replaces anything; a part of a segment already proven free is free. The grasp approaches (pre-grasp to
grasp and back) stay as they are: the gripper goes in and out along its own axis, and the arm stops at each
pre-grasp. The work is bounded by counts, not time, and its random choices come from the solver's seed, so
the result is deterministic.

How short a motion can get: its grasp approaches are fixed, and in joint space no path between the same
pre-grasps is shorter than the straight segment between them (`straight_bound`), free or not.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass, field, replace

import numpy as np

from slrs.rearrange.events import Plan, Solved
from slrs.rearrange.motion import TRANSFER, TRANSIT, ActionMotions, Motion, dense_path, obstacles, verify_actions
from slrs.rearrange.problem import Problem
from slrs.validity.collision import Held
from slrs.validity.continuous import MotionChecker
from slrs.workspace import Workspace

SHORTCUT_BATCHES = 12  # batches of random shortcuts per motion
SHORTCUT_BATCH = 12  # random shortcuts tried (checked together) per batch
PARTIAL_BATCHES = 8  # batches of partial (some joints only) shortcuts per motion
TIDY_BATCHES = 8  # batches of random shortcuts after the partial ones
SMOOTH_ROUNDS = 6  # rounds of corner cutting
CUT = 0.25  # Chaikin: each corner cut a quarter of the way along its two segments
CUTS = (CUT, 0.1, 0.03)  # a corner whose cut is not free tries these shares of its segments in turn
SMOOTH_TURN = 0.05  # rad: corners turning less than this are left alone (a timed trajectory blends them)
SAME = 1e-9  # rad: points this close are one waypoint
# m: a new segment must keep the safety margin plus this. Shortcuts and cuts end where they stop being free, so
# without it a segment could pass the margin by micrometres, and a re-check that samples it differently (the plan
# file's own checker, check_plan) could not certify it; the plan is still re-checked at the margin itself.
SLACK = 0.001
_SLACKED: weakref.WeakKeyDictionary[MotionChecker, MotionChecker] = weakref.WeakKeyDictionary()


@dataclass
class PostprocessResult:
    """What the pass did to one plan: its actions, seconds, segments checked, and joint-space lengths (rad)."""

    actions: list[ActionMotions]
    seconds: float
    checks: int
    raw_length: float
    shortcut_length: float
    length: float
    errors: list[str]  # the final re-check's findings (empty: the pass's plan is reported; else the raw one)
    shortcut_actions: list[ActionMotions] = field(default_factory=list)  # the motions before smoothing
    smooth_seconds: float = 0.0  # of `seconds`, the smoothing's


def path_length(path: np.ndarray) -> float:
    """Joint-space length of a waypoint path (rad): the sum of its steps' Euclidean norms."""
    path = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


def corners(path: np.ndarray) -> np.ndarray:
    """The path's vertices: its first and last waypoint and every waypoint where it changes direction
    (waypoints along one straight line, as a densified roadmap edge has, are dropped)."""
    path = np.asarray(path, dtype=float)
    keep = [path[0]]
    for q in path[1:]:
        if np.max(np.abs(q - keep[-1])) > SAME:
            keep.append(q)
    V = np.array(keep)
    if len(V) < 3:
        return V
    out = [V[0]]
    for i in range(1, len(V) - 1):
        u, w = V[i] - out[-1], V[i + 1] - V[i]
        if float(np.max(np.abs(u / np.linalg.norm(u) - w / np.linalg.norm(w)))) > SAME:
            out.append(V[i])
    out.append(V[-1])
    return np.array(out)


def slacked(motion: MotionChecker) -> MotionChecker:
    """The same checker keeping the margin plus SLACK (one per checker, kept while it lives)."""
    if motion not in _SLACKED:
        _SLACKED[motion] = MotionChecker(motion.checker, motion.margin + SLACK, tuple(motion.supports),
                                         motion.resolution)
    return _SLACKED[motion]


def _checks(ws: Workspace) -> int:
    """Segments checked so far by the workspace's checker and by its slacked twin (the new segments')."""
    return ws.motion.checks + slacked(ws.motion).checks


class _Free:
    """Straight segments checked in continuous time among one motion's obstacles (counting them), keeping the
    margin plus SLACK."""

    def __init__(self, ws: Workspace, objects: list, held: Held | None) -> None:
        self.motion, self.objects, self.held = slacked(ws.motion), objects, held
        self.checks = 0

    def __call__(self, Qa: np.ndarray, Qb: np.ndarray) -> np.ndarray:
        Qa, Qb = np.atleast_2d(Qa), np.atleast_2d(Qb)
        self.checks += len(Qa)
        return self.motion.segments_free(Qa, Qb, self.objects, self.held)


def reduce_vertices(V: np.ndarray, free: _Free) -> np.ndarray:
    """Greedy shortcutting: from each kept vertex, straight to the farthest later vertex it sees."""
    out, i, n = [V[0]], 0, len(V)
    while i < n - 1:
        j = i + 1
        if i + 2 < n:
            cand = np.arange(n - 1, i + 1, -1)
            ok = free(np.repeat(V[i][None], len(cand), axis=0), V[cand])
            if ok.any():
                j = int(cand[np.argmax(ok)])
        out.append(V[j])
        i = j
    return np.array(out)


def _at(V: np.ndarray, cum: np.ndarray, s: float) -> tuple[int, np.ndarray]:
    """The segment index and point at arc length s along vertices V (cumulative lengths cum)."""
    i = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(V) - 2))
    seg = cum[i + 1] - cum[i]
    f = 0.0 if seg <= 0 else (s - cum[i]) / seg
    return i, V[i] + min(max(f, 0.0), 1.0) * (V[i + 1] - V[i])


def _join(points: list[np.ndarray]) -> np.ndarray:
    out = [points[0]]
    for q in points[1:]:
        if np.max(np.abs(q - out[-1])) > SAME:
            out.append(q)
    return np.array(out)


def random_shortcuts(V: np.ndarray, free: _Free, rng: np.random.Generator,
                     batches: int = SHORTCUT_BATCHES, batch: int = SHORTCUT_BATCH) -> np.ndarray:
    """Shortcuts between random points of the path: per batch, `batch` pairs checked at once, the free ones
    applied best gain first as long as they do not overlap."""
    for _ in range(batches):
        if len(V) < 3:
            break
        seg = np.linalg.norm(np.diff(V, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        total = float(cum[-1])
        # Half the pairs anywhere, half within a third of the path of each other (local zig-zags).
        a = rng.uniform(0.0, total, batch)
        span = np.where(np.arange(batch) % 2 == 0, rng.uniform(0.0, total, batch),
                        a + rng.uniform(-total / 3, total / 3, batch))
        s1, s2 = np.minimum(a, span).clip(0.0, total), np.maximum(a, span).clip(0.0, total)
        cands = []
        for x, y in zip(s1, s2):
            i, p = _at(V, cum, float(x))
            j, q = _at(V, cum, float(y))
            gain = (y - x) - float(np.linalg.norm(q - p))
            if j > i and gain > 1e-6:
                cands.append((float(x), float(y), i, j, np.array([p, q]), gain))
        if not cands:
            continue
        ok = free(np.array([c[4][0] for c in cands]), np.array([c[4][1] for c in cands]))
        V = _apply_best(V, [c for c, f in zip(cands, ok) if f])
    return V


def _apply_best(V: np.ndarray, cands: list[tuple]) -> np.ndarray:
    """Free shortcuts (x, y, i, j, points, gain): the stretch of V between arc lengths x and y (segments i to
    j) replaced by `points` (from the point at x to the point at y), best gain first while they do not
    overlap."""
    chosen: list[tuple] = []
    for c in sorted(cands, key=lambda c: -c[5]):
        if all(c[1] < d[0] or c[0] > d[1] for d in chosen):
            chosen.append(c)
    # Right to left, so the arc lengths of the shortcuts still to apply stay those of the old path.
    for _x, _y, i, j, points, _gain in sorted(chosen, key=lambda c: -c[0]):
        V = _join([*V[:i + 1], *points, *V[j + 1:]])
    return V


def partial_shortcuts(V: np.ndarray, free: _Free, rng: np.random.Generator,
                      batches: int = PARTIAL_BATCHES, batch: int = SHORTCUT_BATCH) -> np.ndarray:
    """Partial shortcuts: between two random points p, q of the path, a random subset of the joints moves
    straight from p to q (in step with the path's arc length) while the others keep their course. Per batch,
    `batch` of them are checked at once (every segment of each), and the free ones applied best gain first as
    long as they do not overlap."""
    dof = V.shape[1]
    for _ in range(batches):
        if len(V) < 3:
            break
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(V, axis=0), axis=1))])
        cands = []
        for _k in range(batch):
            x, y = np.sort(rng.uniform(0.0, float(cum[-1]), 2))
            i, p = _at(V, cum, float(x))
            j, q = _at(V, cum, float(y))
            joints = np.asarray(rng.random(dof) < 0.5)
            if j <= i or not joints.any():
                continue
            old = np.array([p, *V[i + 1:j + 1], q])
            s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(old, axis=0), axis=1))])
            if s[-1] <= 0:
                continue
            new = old.copy()
            new[:, joints] = p[joints] + (s / s[-1])[:, None] * (q[joints] - p[joints])
            gain = path_length(old) - path_length(new)
            if gain > 1e-6:
                cands.append((float(x), float(y), i, j, new, gain))
        if not cands:
            continue
        ok = free(np.concatenate([c[4][:-1] for c in cands]), np.concatenate([c[4][1:] for c in cands]))
        ends = np.cumsum([len(c[4]) - 1 for c in cands])
        fine = [bool(ok[e - len(c[4]) + 1:e].all()) for c, e in zip(cands, ends)]
        V = _apply_best(V, [c for c, f in zip(cands, fine) if f])
    return V


def shortcut(V: np.ndarray, free: _Free, rng: np.random.Generator) -> np.ndarray:
    """A path's vertices shortcut (step 1 of the module): greedy, random, partial, then tidied up."""
    if len(V) < 3:
        return V
    V = random_shortcuts(reduce_vertices(V, free), free, rng)
    V = partial_shortcuts(V, free, rng)
    return random_shortcuts(reduce_vertices(corners(V), free), free, rng, batches=TIDY_BATCHES)


def _turns(V: np.ndarray) -> np.ndarray:
    """The angle (rad) each interior vertex turns by."""
    u, w = V[1:-1] - V[:-2], V[2:] - V[1:-1]
    cos = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
    return np.arccos(np.clip(cos, -1.0, 1.0))


def smooth(V: np.ndarray, free: _Free, rounds: int = SMOOTH_ROUNDS) -> np.ndarray:
    """Corner cutting: each corner turning more than SMOOTH_TURN is replaced by the chord between the points
    CUT of the way along its two segments where that chord is proven free, else by the first free chord of
    the smaller CUTS, else kept; the ends stay."""
    for _ in range(rounds):
        if len(V) < 3:
            break
        todo = np.nonzero(_turns(V) > SMOOTH_TURN)[0]
        a, b = np.zeros((len(V) - 2, V.shape[1])), np.zeros((len(V) - 2, V.shape[1]))
        ok = np.zeros(len(V) - 2, dtype=bool)
        for c in CUTS:
            if len(todo) == 0:
                break
            ca = V[1:-1][todo] + c * (V[:-2][todo] - V[1:-1][todo])
            cb = V[1:-1][todo] + c * (V[2:][todo] - V[1:-1][todo])
            f = free(ca, cb)
            a[todo[f]], b[todo[f]], ok[todo[f]] = ca[f], cb[f], True
            todo = todo[~f]
        if not ok.any():
            break
        pts: list[np.ndarray] = [V[0]]
        for k in range(1, len(V) - 1):
            pts += [a[k - 1], b[k - 1]] if ok[k - 1] else [V[k]]
        pts.append(V[-1])
        V = _join(pts)
    return V


def straight_bound(ws: Workspace, m: Motion) -> float:
    """No path of this motion can be shorter (rad): its fixed grasp approaches plus the straight segment
    between the ends of the part post-processing may change, whether that segment is free or not."""
    head, mid, tail = _segments(m, ws)
    return (float(np.linalg.norm(mid[-1] - mid[0])) + (path_length(head) if head is not None else 0.0)
            + (path_length(tail) if tail is not None else 0.0))


def _segments(m: Motion, ws: Workspace) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None]:
    """A motion cut into (fixed head, the part to improve, fixed tail): the grasp approaches stay."""
    rm = ws.roadmap
    Q = rm.nodes[m.nodes]
    if m.kind == TRANSIT and len(Q) >= 2:  # robot ... pre-grasp, then in to the grasp
        return None, Q[:-1], Q[-2:]
    if m.kind == TRANSFER and len(Q) >= 3:  # grasp, out to its pre-grasp ... place pre-grasp, in to the grasp
        return Q[:2], Q[1:-1], Q[-2:]
    return None, Q, None


def _whole(ws: Workspace, m: Motion, head: np.ndarray | None, V: np.ndarray, tail: np.ndarray | None) -> Motion:
    """The motion along its fixed head, the improved vertices V and its fixed tail (dense)."""
    pieces = ([head] if head is not None else []) + [V] + ([tail] if tail is not None else [])
    verts = _join([q for p in pieces for q in p])
    raw = m.path if m.raw_path is None else m.raw_path
    return replace(m, path=dense_path(verts, ws.roadmap.resolution), raw_path=raw)


def improve_motion(ws: Workspace, m: Motion, objects: list, held: Held | None, rng: np.random.Generator,
                   smooth_rounds: int = SMOOTH_ROUNDS) -> tuple[Motion, int, float, Motion, float]:
    """One motion shortcut and smoothed (see the module): the motion, segments checked, shortcut length, the
    shortcut motion (before smoothing) and the seconds the smoothing took."""
    head, mid, tail = _segments(m, ws)
    free = _Free(ws, objects, held)
    V = shortcut(corners(mid), free, rng)
    cut = path_length(V)
    t0 = time.perf_counter()
    smoothed = smooth(V, free, smooth_rounds)
    smooth_s = time.perf_counter() - t0
    whole = cut + (path_length(head) if head is not None else 0.0) + (path_length(tail) if tail is not None else 0.0)
    return _whole(ws, m, head, smoothed, tail), free.checks, whole, _whole(ws, m, head, V, tail), smooth_s


def postprocess_actions(ws: Workspace, problem: Problem, actions: list[ActionMotions], seed: int = 0,
                        smooth_rounds: int = SMOOTH_ROUNDS) -> PostprocessResult:
    """Every motion of a validated plan shortcut and smoothed, then the whole plan re-checked (see the module).

    `smooth_rounds` = 0 gives the shortcut motions alone (the same ones the smoothing starts from, which
    `shortcut_actions` holds either way, not re-checked). If the final re-check finds anything (every new
    segment was already proven free, so it should not), `errors` says what and the raw actions are returned.
    """
    t0 = time.perf_counter()
    before = _checks(ws)
    arr = list(problem.start)
    out: list[ActionMotions] = []
    cuts: list[ActionMotions] = []
    raw_len = short_len = smooth_s = 0.0
    for k, act in enumerate(actions):
        motions, cut_motions = [], []
        for j, m in enumerate(act.motions):
            carrying = m.kind == TRANSFER
            objects = obstacles(ws, problem, tuple(arr), act.obj if carrying else None)
            held = ws.held_of(act.pick_grasp) if carrying else None
            rng = np.random.default_rng([int(seed), k, j])
            new, _, cut, cut_motion, s = improve_motion(ws, m, objects, held, rng, smooth_rounds)
            raw_len += path_length(m.path)
            short_len += cut
            smooth_s += s
            motions.append(new)
            cut_motions.append(cut_motion)
            if carrying:
                arr[act.obj] = act.to_p
        out.append(replace(act, motions=motions))
        cuts.append(replace(act, motions=cut_motions))
    errors = verify_actions(ws, problem, out)
    length = sum(path_length(m.path) for a in out for m in a.motions)
    if errors:
        out, length, short_len = actions, raw_len, raw_len
    return PostprocessResult(out, time.perf_counter() - t0, _checks(ws) - before, raw_len, short_len, length,
                             errors, cuts, smooth_s)


def postprocess_solved(ws: Workspace, end: Solved, seed: int = 0) -> Solved:
    """A Solved event with its plan's motions post-processed and the pass's cost and lengths in its stats."""
    res = postprocess_actions(ws, end.plan.problem, end.plan.actions, seed)
    stats = replace(end.stats, postprocessed=not res.errors, postprocess_s=res.seconds, postprocess_checks=res.checks,
                    raw_motion_length=res.raw_length, shortcut_motion_length=res.shortcut_length,
                    motion_length=res.length)
    plan: Plan = replace(end.plan, actions=res.actions)
    return Solved(plan, stats, end.t)
