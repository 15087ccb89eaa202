"""Timed trajectories: a plan file's motions timed within the arm's joint velocity and acceleration limits.

Each motion is cut into pieces at its rest points: its ends (the arm is at rest at every grasp and
pre-grasp), the ends of its grasp approaches (its first straight run for a transfer or a retreat, its last
for a transit or a transfer) and every corner turning more than STOP_TURN radians, where no velocity-smooth
motion can follow the straight segments without stopping. Each piece is a cubic spline through its
waypoints (a straight piece stays straight), timed by toppra's time-optimal parameterisation (TOPP-RA) from
rest to rest under the velocity and acceleration limits, so the velocity is continuous everywhere. toppra
meets the limits at its grid points; the pass samples every piece four times as finely as it writes it, and
re-times a piece with proportionally lower limits until the samples stay within the limits.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slrs.core.errors import SlrsError
from slrs.rearrange.events import Plan
from slrs.rearrange.motion import TRANSFER, dense_path, obstacles
from slrs.workspace import Workspace

STOP_TURN = 0.1  # rad: the arm stops at corners turning more than this
DT = 0.01  # s between the written points
CHECK_FACTOR = 4  # samples per written interval the limits are checked on
GRID = 0.01  # rad of path length between toppra's grid points (at least MIN_GRID of them per piece)
MIN_GRID = 20
MAX_RETIMES = 8
SAFETY = 0.98  # a re-timed piece's limits: this share of what keeps the samples within the limits
# rad/s^2 per joint when the caller gives none (a URDF has no acceleration limits): of the order MoveIt
# configurations of UR arms use; set the arm's own with --max-acceleration.
DEFAULT_ACCELERATION = 5.0


class TimingError(SlrsError):
    """Bad limits for timing a trajectory (one line naming the value)."""


@dataclass
class Piece:
    """A stretch of one motion timed from rest to rest: its samples (times from the piece's start)."""

    t: np.ndarray  # (n,)
    q: np.ndarray  # (n, dof)
    v: np.ndarray
    a: np.ndarray
    deviation: float  # rad: farthest the timed curve gets from the piece's straight segments (max over joints)


def _runs(path: np.ndarray, tol: float = 1e-9) -> list[int]:
    """Indices of the waypoints where the path turns (and its ends)."""
    cut = [0]
    for i in range(1, len(path) - 1):
        u, w = path[i] - path[cut[-1]], path[i + 1] - path[i]
        nu, nw = float(np.linalg.norm(u)), float(np.linalg.norm(w))
        if nu > 0 and nw > 0 and float(np.max(np.abs(u / nu - w / nw))) > tol:
            cut.append(i)
    cut.append(len(path) - 1)
    return cut


def stops(path: np.ndarray, stop_turn: float = STOP_TURN) -> list[int]:
    """Waypoint indices where the arm is at rest along a motion of this kind (see the module)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return [0]
    corners = _runs(path)
    out = {0, len(path) - 1}
    for k in range(1, len(corners) - 1):
        i = corners[k]
        u, w = path[i] - path[corners[k - 1]], path[corners[k + 1]] - path[i]
        cos = float(u @ w) / max(float(np.linalg.norm(u) * np.linalg.norm(w)), 1e-300)
        if np.arccos(np.clip(cos, -1.0, 1.0)) > stop_turn:
            out.add(i)
    return sorted(out)


def time_piece(path: np.ndarray, vmax: np.ndarray, amax: np.ndarray, dt: float = DT) -> Piece:
    """One piece (waypoints (W, dof), W >= 2) timed rest to rest within |v| <= vmax, |a| <= amax (dof,)."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ta.setup_logging("WARNING")
    keep = np.concatenate([[True], np.linalg.norm(np.diff(path, axis=0), axis=1) > 1e-12])
    path = path[keep]
    if len(path) < 2:
        z = np.zeros((1, path.shape[1]))
        return Piece(np.zeros(1), path[:1].copy(), z, z.copy(), 0.0)
    ss = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    spline = ta.SplineInterpolator(ss, path) if len(path) > 2 else None
    if spline is None:  # a straight piece: the line itself
        spline = ta.SplineInterpolator(ss, path, bc_type="natural")
    grid = np.linspace(0.0, ss[-1], max(MIN_GRID, int(np.ceil(ss[-1] / GRID)) + 1))
    scale = 1.0
    for _ in range(MAX_RETIMES):
        lims = [constraint.JointVelocityConstraint(np.stack([-vmax * scale, vmax * scale], axis=1)),
                constraint.JointAccelerationConstraint(np.stack([-amax * scale, amax * scale], axis=1))]
        traj = algo.TOPPRA(lims, spline, gridpoints=grid, parametrizer="ParametrizeConstAccel").compute_trajectory(0, 0)
        if traj is None:
            raise TimingError("toppra found no parameterisation within the limits for a motion")
        n = max(2, int(np.ceil(traj.duration / dt)) + 1)
        fine = np.linspace(0.0, traj.duration, (n - 1) * CHECK_FACTOR + 1)
        over = max(float(np.max(np.abs(traj(fine, 1)) / vmax)), float(np.max(np.abs(traj(fine, 2)) / amax)))
        if over <= 1.0:
            break
        scale *= SAFETY / over
    else:
        raise TimingError(f"could not keep a motion within the limits after {MAX_RETIMES} re-timings")
    t = np.linspace(0.0, traj.duration, n)
    q, v, a = traj(t), traj(t, 1), traj(t, 2)
    q[0], q[-1], v[0], v[-1] = path[0], path[-1], 0.0, 0.0
    return Piece(t, q, v, a, _deviation(traj(fine), path))


def _deviation(q: np.ndarray, path: np.ndarray) -> float:
    """Largest distance (max over joints) of configurations q (n, dof) from the polyline through `path`."""
    # Nearest point of the polyline, segment by segment (pieces are short: a few hundred waypoints).
    a, b = path[:-1], path[1:]
    d = b - a
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    best = np.full(len(q), np.inf)
    for lo in range(0, len(q), 256):
        x = q[lo:lo + 256]
        u = np.clip(np.einsum("nij,ij->ni", x[:, None, :] - a[None], d) / dd[None], 0.0, 1.0)
        near = a[None] + u[..., None] * d[None]
        best[lo:lo + 256] = np.min(np.max(np.abs(x[:, None, :] - near), axis=2), axis=1)
    return float(best.max())


def urdf_velocity_limits(urdf: str | Path, joint_names: list[str]) -> np.ndarray:
    """The joints' velocity limits (rad/s, or m/s for slides) from a URDF's <limit velocity=...>; inf where
    a joint gives none (or zero)."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as e:
        raise TimingError(f"{urdf}: cannot read the joint limits ({e})") from None
    found: dict[str, float] = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        if lim is not None and lim.get("velocity") is not None:
            try:
                found[str(j.get("name"))] = float(lim.get("velocity", "inf"))
            except ValueError:
                raise TimingError(f"{urdf}: joint {j.get('name')!r}: velocity limit "
                                  f"{lim.get('velocity')!r} is not a number") from None
    out = np.array([found.get(n, np.inf) for n in joint_names], dtype=float)
    out[~(out > 0)] = np.inf
    return out


def arm_limits(ws: Workspace, joint_speed: float | None = None,
               acceleration: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration limits (dof,) for timing: the URDF's velocity limits, capped at `joint_speed`
    if given, and `acceleration` (default DEFAULT_ACCELERATION) for every joint."""
    v = urdf_velocity_limits(ws.robot.urdf_path, list(ws.robot.joint_names))
    if joint_speed is not None:
        v = np.minimum(v, float(joint_speed))
    if not np.all(np.isfinite(v)):
        names = [n for n, x in zip(ws.robot.joint_names, v) if not np.isfinite(x)]
        raise TimingError(f"{ws.robot.urdf_path}: no velocity limit for {', '.join(names)}; give --joint-speed")
    a = np.full(len(v), DEFAULT_ACCELERATION if acceleration is None else float(acceleration))
    return v, a


def check_trajectory(ws: Workspace, plan: Plan, traj: dict[str, Any]) -> list[str]:
    """Re-check a timed trajectory of `plan` in continuous time: the straight segments between its points (at
    the roadmap's resolution), motion by motion, against the objects as they stand then (holding the carried
    one), with the safety margin. An empty list: free."""
    problem = plan.problem
    arr = list(problem.start)
    Q = np.array([p["positions"] for p in traj["points"]], dtype=float)
    errors = []
    motions = iter(traj["motions"])
    for k, act in enumerate(plan.actions):
        for m in act.motions:
            entry = next(motions)
            carrying = m.kind == TRANSFER
            objects = obstacles(ws, problem, tuple(arr), act.obj if carrying else None)
            held = ws.held_of(act.pick_grasp) if carrying else None
            lo = max(entry["first_point"] - 1, 0)  # from where the previous motion ended
            P = dense_path(Q[lo:entry["last_point"] + 1], ws.roadmap.resolution)
            if not ws.motion.path_free(P, objects, held):
                errors.append(f"action {k + 1} ({problem.names[act.obj]}): the timed {m.kind} is not free "
                              f"(continuous-time, safety margin {ws.motion.margin} m)")
            if carrying:
                arr[act.obj] = act.to_p
    return errors


def timed_trajectory(data: dict[str, Any], velocity: np.ndarray, acceleration: np.ndarray,
                     dt: float = DT, stop_turn: float = STOP_TURN) -> dict[str, Any]:
    """A plan file's JSON object as a ROS JointTrajectory-shaped object timed within the limits (dof,) rad/s
    and rad/s^2: `joint_names`, `points` with `positions`, `velocities`, `accelerations` and
    `time_from_start` ({"sec", "nanosec"}) every `dt` seconds (and at every rest point), `motions` (which
    points belong to which motion, and its `duration`), the `duration` of the whole plan, the `limits` used
    and `max_deviation` (rad, see Piece). The arm stops at corners turning more than `stop_turn` (0: at every
    waypoint where the path turns, so the points lie on the path's straight segments)."""
    vmax, amax = np.asarray(velocity, dtype=float), np.asarray(acceleration, dtype=float)
    names = list(data["robot"]["joint_names"])
    for label, x in (("velocity", vmax), ("acceleration", amax)):
        if x.shape != (len(names),) or not np.all(np.isfinite(x)) or not np.all(x > 0):
            raise TimingError(f"{label} limits: {len(names)} positive numbers expected, got {x.tolist()}")
    if not (np.isfinite(dt) and dt > 0):
        raise TimingError(f"time step must be a positive number of seconds, got {dt!r}")
    T: list[float] = []
    Q: list[np.ndarray] = []
    V: list[np.ndarray] = []
    A: list[np.ndarray] = []
    motions, t0, dev = [], 0.0, 0.0
    for k, act in enumerate(data["actions"]):
        for m in act["motions"]:
            path = np.asarray(m["path"], dtype=float)
            first, start = len(T), t0
            at = stops(path, stop_turn)
            for i, j in zip(at[:-1], at[1:]) if len(at) > 1 else [(0, 0)]:
                piece = time_piece(path[i:j + 1], vmax, amax, dt)
                dev = max(dev, piece.deviation)
                skip = 1 if T and np.max(np.abs(piece.q[0] - Q[-1])) <= 1e-12 else 0
                T += list(t0 + piece.t[skip:])
                Q += list(piece.q[skip:])
                V += list(piece.v[skip:])
                A += list(piece.a[skip:])
                t0 += float(piece.t[-1])
            motions.append({"action": k, "object": act["object"], "kind": m["kind"], "held": m["held"],
                            "first_point": first, "last_point": len(T) - 1, "duration": t0 - start})
    points = []
    for t, q, v, a in zip(T, Q, V, A):
        sec = int(np.floor(t))
        ns = int(round((t - sec) * 1e9))
        if ns >= 1_000_000_000:
            sec, ns = sec + 1, ns - 1_000_000_000
        points.append({"positions": q.tolist(), "velocities": v.tolist(), "accelerations": a.tolist(),
                       "time_from_start": {"sec": sec, "nanosec": ns}})
    return {"joint_names": names, "points": points, "motions": motions, "duration": t0,
            "limits": {"velocity": vmax.tolist(), "acceleration": amax.tolist()}, "max_deviation": dev}


def constant_speed_duration(data: dict[str, Any], velocity: np.ndarray) -> float:
    """Seconds to run a plan file's waypoints at constant speed, every joint within its velocity limit and no
    acceleration limit (the velocity jumps at every waypoint): the baseline timed trajectories are set against."""
    vmax = np.asarray(velocity, dtype=float)
    total = 0.0
    for act in data["actions"]:
        for m in act["motions"]:
            P = np.asarray(m["path"], dtype=float)
            if len(P) > 1:
                total += float(np.max(np.abs(np.diff(P, axis=0)) / vmax, axis=1).sum())
    return total
