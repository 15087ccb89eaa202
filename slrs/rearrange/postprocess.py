"""Motion post-processing: shorter, smoother arm motions for a validated plan, each piece proven free.

A roadmap motion follows the PRM's nodes, so it zig-zags. For every motion of a plan this pass

1. shortcuts it: a greedy pass joins each waypoint to the farthest later one it sees by a straight segment,
   then random shortcuts (two points anywhere on the path, joined straight) cut what is left, a batch at a
   time, keeping the best non-overlapping ones;
2. smooths it by corner cutting (Chaikin's scheme: every corner replaced by the chord between the points a
   quarter of the way along its two segments; repeated, its limit is a quadratic B-spline); a cut whose
   chord is not proven free keeps its corner, so the result is never worse than the shortcut path;
3. re-checks the whole plan (`verify_actions`) before it is reported.

Every new straight segment is checked by the workspace's continuous-time checker (`ws.motion`, with its
safety margin), against the objects as they stand during that motion and holding the carried object, before
it replaces anything; a part of a segment already proven free is free. The grasp approaches (pre-grasp to
grasp and back) stay as they are: the gripper goes in and out along its own axis, and the arm stops at each
pre-grasp. The work is bounded by counts, not time, and its random choices come from the solver's seed, so
the result is deterministic.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from slrs.rearrange.events import Plan, Solved
from slrs.rearrange.motion import TRANSFER, TRANSIT, ActionMotions, Motion, dense_path, obstacles, verify_actions
from slrs.rearrange.problem import Problem
from slrs.validity.collision import Held
from slrs.workspace import Workspace

SHORTCUT_BATCHES = 8  # batches of random shortcuts per motion
SHORTCUT_BATCH = 12  # random shortcuts tried (checked together) per batch
SMOOTH_ROUNDS = 3  # rounds of corner cutting
CUT = 0.25  # Chaikin: each corner cut a quarter of the way along its two segments
MIN_TURN = 1e-3  # rad: corners turning less than this are left alone (nothing to gain)
SAME = 1e-9  # rad: points this close are one waypoint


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


class _Free:
    """Straight segments checked in continuous time among one motion's obstacles (counting them)."""

    def __init__(self, ws: Workspace, objects: list, held: Held | None) -> None:
        self.ws, self.objects, self.held = ws, objects, held
        self.checks = 0

    def __call__(self, Qa: np.ndarray, Qb: np.ndarray) -> np.ndarray:
        Qa, Qb = np.atleast_2d(Qa), np.atleast_2d(Qb)
        self.checks += len(Qa)
        return self.ws.motion.segments_free(Qa, Qb, self.objects, self.held)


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
                cands.append((float(x), float(y), i, j, p, q, gain))
        if not cands:
            continue
        ok = free(np.array([c[4] for c in cands]), np.array([c[5] for c in cands]))
        chosen: list[tuple] = []
        for c in sorted((c for c, f in zip(cands, ok) if f), key=lambda c: -c[6]):
            if all(c[1] < d[0] or c[0] > d[1] for d in chosen):
                chosen.append(c)
        # Right to left, so the arc lengths of the shortcuts still to apply stay those of the old path.
        for _x, _y, i, j, p, q, _gain in sorted(chosen, key=lambda c: -c[0]):
            V = _join([*V[:i + 1], p, q, *V[j + 1:]])
    return V


def smooth(V: np.ndarray, free: _Free, rounds: int = SMOOTH_ROUNDS) -> np.ndarray:
    """Corner cutting: each corner's chord between the points CUT of the way along its segments replaces the
    corner where that chord is proven free; the ends stay."""
    for _ in range(rounds):
        if len(V) < 3:
            break
        a = V[1:-1] + CUT * (V[:-2] - V[1:-1])
        b = V[1:-1] + CUT * (V[2:] - V[1:-1])
        u, w = V[1:-1] - V[:-2], V[2:] - V[1:-1]
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
        turn = np.arccos(np.clip(cos, -1.0, 1.0))
        want = np.nonzero(turn > MIN_TURN)[0]
        if len(want) == 0:
            break
        ok = np.zeros(len(V) - 2, dtype=bool)
        ok[want] = free(a[want], b[want])
        if not ok.any():
            break
        pts: list[np.ndarray] = [V[0]]
        for k in range(1, len(V) - 1):
            pts += [a[k - 1], b[k - 1]] if ok[k - 1] else [V[k]]
        pts.append(V[-1])
        V = _join(pts)
    return V


def _segments(m: Motion, ws: Workspace) -> tuple[np.ndarray | None, np.ndarray, np.ndarray | None]:
    """A motion cut into (fixed head, the part to improve, fixed tail): the grasp approaches stay."""
    rm = ws.roadmap
    Q = rm.nodes[m.nodes]
    if m.kind == TRANSIT and len(Q) >= 2:  # robot ... pre-grasp, then in to the grasp
        return None, Q[:-1], Q[-2:]
    if m.kind == TRANSFER and len(Q) >= 3:  # grasp, out to its pre-grasp ... place pre-grasp, in to the grasp
        return Q[:2], Q[1:-1], Q[-2:]
    return None, Q, None


def improve_motion(ws: Workspace, m: Motion, objects: list, held: Held | None, rng: np.random.Generator,
                   smooth_rounds: int = SMOOTH_ROUNDS) -> tuple[Motion, int, float]:
    """One motion shortcut and smoothed (see the module); the motion, segments checked, shortcut length."""
    head, mid, tail = _segments(m, ws)
    free = _Free(ws, objects, held)
    V = corners(mid)
    if len(V) >= 3:
        V = random_shortcuts(reduce_vertices(V, free), free, rng)
    cut = path_length(V)
    V = smooth(V, free, smooth_rounds)
    pieces = ([head] if head is not None else []) + [V] + ([tail] if tail is not None else [])
    verts = _join([q for p in pieces for q in p])
    path = dense_path(verts, ws.roadmap.resolution)
    whole = cut + (path_length(head) if head is not None else 0.0) + (path_length(tail) if tail is not None else 0.0)
    return replace(m, path=path, raw_path=m.path if m.raw_path is None else m.raw_path), free.checks, whole


def postprocess_actions(ws: Workspace, problem: Problem, actions: list[ActionMotions], seed: int = 0,
                        smooth_rounds: int = SMOOTH_ROUNDS) -> PostprocessResult:
    """Every motion of a validated plan shortcut and smoothed, then the whole plan re-checked (see the module).

    `smooth_rounds` = 0 gives the shortcut motions alone (the same ones the smoothing starts from). If the
    final re-check finds anything (every new segment was already proven free, so it should not),
    `errors` says what and the raw actions are returned.
    """
    t0 = time.perf_counter()
    before = ws.motion.checks
    arr = list(problem.start)
    out: list[ActionMotions] = []
    raw_len = short_len = 0.0
    for k, act in enumerate(actions):
        motions = []
        for j, m in enumerate(act.motions):
            carrying = m.kind == TRANSFER
            objects = obstacles(ws, problem, tuple(arr), act.obj if carrying else None)
            held = ws.held_of(act.pick_grasp) if carrying else None
            rng = np.random.default_rng([int(seed), k, j])
            new, _, cut = improve_motion(ws, m, objects, held, rng, smooth_rounds)
            raw_len += path_length(m.path)
            short_len += cut
            motions.append(new)
            if carrying:
                arr[act.obj] = act.to_p
        out.append(replace(act, motions=motions))
    errors = verify_actions(ws, problem, out)
    length = sum(path_length(m.path) for a in out for m in a.motions)
    if errors:
        out, length, short_len = actions, raw_len, raw_len
    return PostprocessResult(out, time.perf_counter() - t0, ws.motion.checks - before, raw_len, short_len, length,
                             errors)


def postprocess_solved(ws: Workspace, end: Solved, seed: int = 0) -> Solved:
    """A Solved event with its plan's motions post-processed and the pass's cost and lengths in its stats."""
    res = postprocess_actions(ws, end.plan.problem, end.plan.actions, seed)
    stats = replace(end.stats, postprocessed=not res.errors, postprocess_s=res.seconds, postprocess_checks=res.checks,
                    raw_motion_length=res.raw_length, shortcut_motion_length=res.shortcut_length,
                    motion_length=res.length)
    plan: Plan = replace(end.plan, actions=res.actions)
    return Solved(plan, stats, end.t)
