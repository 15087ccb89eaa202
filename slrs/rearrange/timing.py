"""Timed trajectories: a plan file's motions timed within the arm's joint velocity and acceleration limits.

Each motion is cut into pieces at its rest points: its ends (the arm is at rest at every grasp and
pre-grasp), the ends of its grasp approaches (its first straight run for a transfer, its last for a
transit or a transfer) and every corner turning more than STOP_TURN radians, where no velocity-smooth
motion can follow the straight segments without stopping (post-processing cuts the corners of a motion
until they turn less than that, where it can prove the cuts free). Each piece is a cubic spline through its
waypoints (a straight piece stays straight), timed by toppra's time-optimal parameterisation (TOPP-RA) from
rest to rest under the velocity and acceleration limits, so the velocity is continuous everywhere. toppra
meets the limits at its grid points, which are spaced GRID apart and put at every waypoint and half-way
between waypoints (where the spline bends); the pass samples every piece four times as finely as it writes
it, and re-times a piece with proportionally lower limits until the samples stay within the limits.

The spline blends the small corners, so it leaves the checked segments by up to `max_deviation` (a few
1e-4 rad). `checked_trajectory` re-checks the timed points of every motion in continuous time; where a motion
fails, the arm also stops at the corners near there and the motion is re-timed and re-checked, a few times,
and a motion that still fails stops at every corner, its points then on the checked segments.

Limits: the URDF's velocity limits; its acceleration limits where a joint's <limit> has an `acceleration`
attribute, else the scene's `robot.max_acceleration` (default 5 rad/s^2); a caller's `joint_speed` and
`acceleration` (`--joint-speed`, `--max-acceleration`) cap every joint.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slrs.core.errors import SlrsError
from slrs.model.scene_spec import DEFAULT_MAX_ACCELERATION
from slrs.rearrange.events import Plan
from slrs.rearrange.motion import TRANSFER, TRANSIT, dense_path, obstacles
from slrs.workspace import Workspace

STOP_TURN = 0.1  # rad: the arm stops at corners turning more than this
DT = 0.01  # s between the written points
CHECK_FACTOR = 4  # samples per written interval the limits are checked on
GRID = 0.01  # rad of path length between toppra's grid points (at least MIN_GRID of them per piece)
MIN_GRID = 20
MAX_RETIMES = 8
RETIME_ROUNDS = 4  # times a motion whose timed points are not free is re-timed stopping near where it fails
STOP_NEAR = 0.1  # rad of path length: it stops at the corners this close to a failing point
SAFETY = 0.995  # a re-timed piece's limits: this share of what keeps the samples within the limits
DEFAULT_ACCELERATION = DEFAULT_MAX_ACCELERATION  # rad/s^2: the scene's robot.max_acceleration when it sets none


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


def stops(path: np.ndarray, stop_turn: float = STOP_TURN, kind: str | None = None) -> list[int]:
    """Waypoint indices where the arm is at rest along a motion of this kind (see the module; None: only its
    ends and corners)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return [0]
    corners = _runs(path)
    out = {0, len(path) - 1}
    if kind in (TRANSIT, TRANSFER) and len(corners) > 2:  # the pre-grasp before the approach
        out.add(corners[-2])
    if kind == TRANSFER and len(corners) > 2:  # the pick pre-grasp after it leaves the grasp
        out.add(corners[1])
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
    grid = np.unique(np.concatenate([grid, ss, (ss[1:] + ss[:-1]) / 2]))  # where the spline bends, too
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


def urdf_limits(urdf: str | Path, joint_names: list[str], attribute: str = "velocity") -> np.ndarray:
    """One limit of the joints from a URDF's <limit> elements (`velocity`: rad/s, or m/s for slides;
    `acceleration`, which some URDFs add: rad/s^2); inf where a joint gives none (or zero)."""
    try:
        root = ET.parse(urdf).getroot()
    except (OSError, ET.ParseError) as e:
        raise TimingError(f"{urdf}: cannot read the joint limits ({e})") from None
    found: dict[str, float] = {}
    for j in root.iter("joint"):
        lim = j.find("limit")
        if lim is not None and lim.get(attribute) is not None:
            try:
                found[str(j.get("name"))] = float(lim.get(attribute, "inf"))
            except ValueError:
                raise TimingError(f"{urdf}: joint {j.get('name')!r}: {attribute} limit "
                                  f"{lim.get(attribute)!r} is not a number") from None
    out = np.array([found.get(n, np.inf) for n in joint_names], dtype=float)
    out[~(out > 0) | ~np.isfinite(out)] = np.inf
    return out


def urdf_velocity_limits(urdf: str | Path, joint_names: list[str]) -> np.ndarray:
    """The joints' velocity limits from a URDF (see urdf_limits)."""
    return urdf_limits(urdf, joint_names, "velocity")


def arm_limits(ws: Workspace, joint_speed: float | None = None,
               acceleration: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration limits (dof,) for timing: the URDF's velocity limits, capped at `joint_speed`
    if given; the URDF's acceleration limits where it gives them, else the scene's robot.max_acceleration,
    every joint capped at `acceleration` if given (which then replaces the scene's value)."""
    names = list(ws.robot.joint_names)
    v = urdf_limits(ws.robot.urdf_path, names, "velocity")
    if joint_speed is not None:
        v = np.minimum(v, float(joint_speed))
    if not np.all(np.isfinite(v)):
        missing = [n for n, x in zip(names, v) if not np.isfinite(x)]
        raise TimingError(f"{ws.robot.urdf_path}: no velocity limit for {', '.join(missing)}; give --joint-speed")
    a = urdf_limits(ws.robot.urdf_path, names, "acceleration")
    fallback = float(ws.scene.spec.robot.max_acceleration if acceleration is None else acceleration)
    a[~np.isfinite(a)] = fallback
    if acceleration is not None:
        a = np.minimum(a, float(acceleration))
    return v, a


def check_trajectory(ws: Workspace, plan: Plan, traj: dict[str, Any]) -> list[str]:
    """Re-check a timed trajectory of `plan` in continuous time: the straight segments between its points (at
    the roadmap's resolution), motion by motion, against the objects as they stand then (holding the carried
    one), with the safety margin. An empty list: free."""
    return [e for _, e, _ in _motion_errors(ws, plan, traj)]


def _motion_errors(ws: Workspace, plan: Plan, traj: dict[str, Any],
                   only: set[int] | None = None) -> list[tuple[int, str, np.ndarray]]:
    """check_trajectory's findings: per motion that is not free (only the motions `only` if given), its index
    (in plan order), a sentence, and the configurations where its failing segments start."""
    problem = plan.problem
    arr = list(problem.start)
    Q = np.array([p["positions"] for p in traj["points"]], dtype=float)
    errors = []
    motions = iter(enumerate(traj["motions"]))
    for k, act in enumerate(plan.actions):
        for m in act.motions:
            i, entry = next(motions)
            carrying = m.kind == TRANSFER
            if only is None or i in only:
                objects = obstacles(ws, problem, tuple(arr), act.obj if carrying else None)
                held = ws.held_of(act.pick_grasp) if carrying else None
                lo = max(entry["first_point"] - 1, 0)  # from where the previous motion ended
                P = dense_path(Q[lo:entry["last_point"] + 1], ws.roadmap.resolution)
                free = ws.motion.path_segments_free(P, objects, held)
                if not free.all():
                    errors.append((i, f"action {k + 1} ({problem.names[act.obj]}): the timed {m.kind} is not "
                                      f"free (continuous-time, safety margin {ws.motion.margin} m)",
                                   P[:len(free)][~free]))
            if carrying:
                arr[act.obj] = act.to_p
    return errors


def _stops_near(path: np.ndarray, where: np.ndarray, radius: float = STOP_NEAR) -> set[int]:
    """The corners of a motion's path within `radius` (rad of path length) of the waypoints nearest to the
    configurations `where` (and at least the corner nearest to each)."""
    path = np.asarray(path, dtype=float)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    corners = np.array(_runs(path))
    out: set[int] = set()
    for q in where:
        s = cum[int(np.argmin(np.linalg.norm(path - q, axis=1)))]
        d = np.abs(cum[corners] - s)
        out.update(int(c) for c in corners[d <= radius])
        out.add(int(corners[np.argmin(d)]))
    return out


def checked_trajectory(ws: Workspace, plan: Plan, data: dict[str, Any], velocity: np.ndarray,
                       acceleration: np.ndarray, dt: float = DT) -> tuple[dict[str, Any], list[str]]:
    """`timed_trajectory` of a plan file's object, re-checked (check_trajectory). Where a motion's timed
    points are not free, the arm stops at the corners of its path near there (within STOP_NEAR of path
    length) and the motion is timed and checked again, at most RETIME_ROUNDS times; one still not free then
    stops at every corner (its points then on its checked segments). The trajectory (its `retimed`: how many
    motions were timed again) and the final check's findings (empty: free)."""
    traj = timed_trajectory(data, velocity, acceleration, dt)
    bad = _motion_errors(ws, plan, traj)
    paths = [np.asarray(m["path"], dtype=float) for a in data["actions"] for m in a["motions"]]
    turns = [STOP_TURN] * len(paths)
    extra: list[set[int]] = [set() for _ in paths]
    retimed = {i for i, _, _ in bad}
    for r in range(RETIME_ROUNDS + 1):
        if not bad:
            break
        for i, _, where in bad:
            if r < RETIME_ROUNDS:
                extra[i] |= _stops_near(paths[i], where)
            else:
                turns[i] = 0.0
        traj = timed_trajectory(data, velocity, acceleration, dt, stop_turns=turns, extra_stops=extra)
        bad = _motion_errors(ws, plan, traj, {i for i, _, _ in bad})
    traj["retimed"] = len(retimed)
    return traj, [e for _, e, _ in bad]


def timed_trajectory(data: dict[str, Any], velocity: np.ndarray, acceleration: np.ndarray,
                     dt: float = DT, stop_turn: float = STOP_TURN,
                     stop_turns: list[float] | None = None,
                     extra_stops: list[set[int]] | None = None) -> dict[str, Any]:
    """A plan file's JSON object as a ROS JointTrajectory-shaped object timed within the limits (dof,) rad/s
    and rad/s^2: `joint_names`, `points` with `positions`, `velocities`, `accelerations` and
    `time_from_start` ({"sec", "nanosec"}) every `dt` seconds (and at every rest point), `motions` (which
    points belong to which motion, and its `duration`), the `duration` of the whole plan, the `limits` used
    and `max_deviation` (rad, see Piece). The arm stops at corners turning more than `stop_turn` (0: at every
    waypoint where the path turns, so the points lie on the path's straight segments); `stop_turns` gives it
    per motion instead (in plan order), and `extra_stops` more waypoint indices per motion where it stops."""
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
    motions: list[dict[str, Any]] = []
    t0 = dev = 0.0
    for k, act in enumerate(data["actions"]):
        for m in act["motions"]:
            path = np.asarray(m["path"], dtype=float)
            first, start = len(T), t0
            turn = stop_turn if stop_turns is None else stop_turns[len(motions)]
            at = stops(path, turn, m["kind"])
            if extra_stops is not None and extra_stops[len(motions)]:
                at = sorted(set(at) | extra_stops[len(motions)])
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
