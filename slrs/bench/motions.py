"""`slrs bench motions`: raw, shortcut and smoothed motions of the same plans, and OMPL's PathSimplifier on them.

For each of `--plans` random problems (the scene's object count; the solver's defaults, motions kept raw)
it measures, per plan:

- joint-space length (rad) of the raw roadmap motions, of the shortcut ones and of the smoothed ones
  (slrs.rearrange.postprocess), and of OMPL's `PathSimplifier.simplifyMax` given the same raw motions and
  the same continuous-time checker as its motion validator (the grasp approaches kept, as ours keeps them);
  and the straight-line bound no variant can beat (`straight_bound`: the grasp approaches plus the straight
  segment between the ends of each motion's changeable part, free or not);
- whether every variant re-checks free (verify_actions: continuous time, with the safety margin), and
  whether its timed trajectory does (`checked_trajectory`, which re-times a motion that does not);
- executed duration under the same limits: each variant timed by slrs.rearrange.timing (toppra, the URDF's
  velocity limits and the acceleration limit), against constant-speed timing of the raw paths (at the
  velocity limits with no acceleration limit, and at the old default of 0.5 rad/s);
- planning time: the search, the shortcutting, the smoothing, OMPL's simplification.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace
from typing import Any

import numpy as np

from slrs.rearrange.events import Solved
from slrs.rearrange.motion import TRANSFER, ActionMotions, dense_path, obstacles, verify_actions
from slrs.rearrange.plan_file import plan_to_dict
from slrs.rearrange.postprocess import _segments, corners, path_length, postprocess_actions, straight_bound
from slrs.rearrange.problem import Problem, random_problem
from slrs.rearrange.solver import Solver
from slrs.rearrange.timing import arm_limits, checked_trajectory, constant_speed_duration
from slrs.workspace import Workspace

OMPL_SEED = 1


def _ompl() -> tuple[Any, Any, Any] | str:
    """OMPL's base, geometric and util modules, or why they cannot be imported."""
    try:
        from ompl import base as ob
        from ompl import geometric as og
        from ompl import util as ou
    except ImportError as e:
        return f"OMPL's Python bindings are not importable here: {e} (pip install ompl)"
    ou.RNG.setSeed(OMPL_SEED)  # once, before OMPL draws anything (it refuses a new seed later)
    return ob, og, ou


def _ompl_simplify(ws: Workspace, mods: tuple[Any, Any, Any], V: np.ndarray, objects: list,
                   held: Any) -> tuple[np.ndarray, int]:
    """OMPL's PathSimplifier.simplifyMax on the waypoints V, every motion checked by ws.motion (continuous
    time, with the margin); the simplified waypoints and the segments OMPL asked about."""
    ob, og, ou = mods
    dof = V.shape[1]
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for j in range(dof):
        bounds.setLow(j, float(ws.robot.lower[j]))
        bounds.setHigh(j, float(ws.robot.upper[j]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    asked = [0]

    def q(s: Any) -> np.ndarray:
        return np.array([s[j] for j in range(dof)])

    class Valid(ob.StateValidityChecker):  # type: ignore[name-defined]
        def isValid(self, s: Any) -> bool:
            return bool(ws.motion.configs_clear(q(s)[None], objects, held)[0])

    class Motion(ob.MotionValidator):  # type: ignore[name-defined]
        def checkMotion(self, s1: Any, s2: Any, *rest: Any) -> bool:
            asked[0] += 1
            return bool(ws.motion.segments_free(q(s1)[None], q(s2)[None], objects, held)[0])

    valid, motion = Valid(si), Motion(si)
    si.setStateValidityChecker(valid)
    si.setMotionValidator(motion)
    si.setup()
    path = og.PathGeometric(si)
    for v in V:
        s = space.allocState()
        for j in range(dof):
            s[j] = float(v[j])
        path.append(s)
    og.PathSimplifier(si).simplifyMax(path)
    out = np.array([q(path.getState(i)) for i in range(path.getStateCount())])
    return out, asked[0]


def _ompl_actions(ws: Workspace, problem: Problem, actions: list[ActionMotions],
                  mods: tuple[Any, Any, Any]) -> tuple[list[ActionMotions], int]:
    """Every motion's improvable part simplified by OMPL (the grasp approaches kept)."""
    arr = list(problem.start)
    out, asked = [], 0
    for act in actions:
        motions = []
        for m in act.motions:
            carrying = m.kind == TRANSFER
            objects = obstacles(ws, problem, tuple(arr), act.obj if carrying else None)
            held = ws.held_of(act.pick_grasp) if carrying else None
            head, mid, tail = _segments(m, ws)
            V = corners(mid)
            if len(V) >= 3:
                V, n = _ompl_simplify(ws, mods, V, objects, held)
                asked += n
            pieces = ([head] if head is not None else []) + [V] + ([tail] if tail is not None else [])
            verts = np.vstack(pieces)
            keep = np.concatenate([[True], np.max(np.abs(np.diff(verts, axis=0)), axis=1) > 1e-12])
            motions.append(replace(m, path=dense_path(verts[keep], ws.roadmap.resolution), raw_path=m.path))
            if carrying:
                arr[act.obj] = act.to_p
        out.append(replace(act, motions=motions))
    return out, asked


def _length(actions: list[ActionMotions]) -> float:
    return sum(path_length(m.path) for a in actions for m in a.motions)


def measure(ws: Workspace, spite: Any, n_objects: int, seed: int, budget: float, vmax: np.ndarray,
            amax: np.ndarray, mods: tuple[Any, Any, Any] | None,
            max_expansions: int | None = None) -> dict[str, Any] | None:
    """One problem's row (None if the solver found no plan)."""
    problem = random_problem(ws, n_objects, seed)
    end = Solver(ws, problem, "slrs", budget, seed=seed, spite=spite.fresh(), postprocess=False,
                 max_expansions=max_expansions).run()
    if not isinstance(end, Solved):
        return None
    raw = end.plan.actions
    # One pass: its shortcut motions (before smoothing) are the shortcut variant, and the time it spent before
    # smoothing that variant's time (the checks are the whole pass's).
    smooth = postprocess_actions(ws, problem, raw, seed)
    variants = {"raw": raw, "shortcut": smooth.shortcut_actions, "smoothed": smooth.actions}
    row: dict[str, Any] = {"seed": seed, "plan_length": len(raw), "search_s": end.stats.total_s,
                           "shortcut_s": smooth.seconds - smooth.smooth_seconds, "smoothed_s": smooth.seconds,
                           "smoothed_checks": smooth.checks, "errors": len(smooth.errors),
                           "bound_length": sum(straight_bound(ws, m) for a in raw for m in a.motions)}
    if mods is not None:
        t3 = time.perf_counter()
        variants["ompl"], row["ompl_checks"] = _ompl_actions(ws, problem, raw, mods)
        row["ompl_s"] = time.perf_counter() - t3
    for name, acts in variants.items():
        row[f"{name}_length"] = _length(acts)
        row[f"{name}_free"] = not verify_actions(ws, problem, acts)
        plan = replace(end.plan, actions=acts)
        data = plan_to_dict(ws, plan, end.stats)
        tr, bad = checked_trajectory(ws, plan, data, vmax, amax)
        row[f"{name}_duration"] = tr["duration"]
        row[f"{name}_timed_free"] = not bad
        row[f"{name}_retimed"] = tr["retimed"]
        if name == "raw":
            row["raw_constant_vlim_duration"] = constant_speed_duration(data, vmax)
            row["raw_constant_05_duration"] = constant_speed_duration(data, np.full(len(vmax), 0.5))
    return row


def summary(rows: list[dict[str, Any]], ompl: bool) -> dict[str, Any]:
    """Medians of the per-plan ratios and times, and how many variants re-checked free."""
    def med(f: Any) -> float:
        return float(statistics.median([f(r) for r in rows])) if rows else float("nan")

    out: dict[str, Any] = {
        "plans": len(rows),
        "shortcut_over_raw_length": med(lambda r: r["shortcut_length"] / r["raw_length"]),
        "smoothed_over_raw_length": med(lambda r: r["smoothed_length"] / r["raw_length"]),
        "bound_over_raw_length": med(lambda r: r["bound_length"] / r["raw_length"]),
        "smoothed_duration_over_raw_timed": med(lambda r: r["smoothed_duration"] / r["raw_duration"]),
        "smoothed_duration_over_raw_constant_vlim": med(lambda r: r["smoothed_duration"]
                                                        / r["raw_constant_vlim_duration"]),
        "smoothed_duration_over_raw_constant_05": med(lambda r: r["smoothed_duration"]
                                                      / r["raw_constant_05_duration"]),
        "median_s": {k: med(lambda r, k=k: r[k]) for k in ("search_s", "shortcut_s", "smoothed_s")
                     + (("ompl_s",) if ompl else ())},
        "median_duration_s": {k: med(lambda r, k=k: r[k]) for k in
                              ("raw_constant_05_duration", "raw_constant_vlim_duration", "raw_duration",
                               "shortcut_duration", "smoothed_duration") + (("ompl_duration",) if ompl else ())},
        "free": {k: sum(r[f"{k}_free"] for r in rows) for k in ("raw", "shortcut", "smoothed")
                 + (("ompl",) if ompl else ())},
        "timed_free": {k: sum(r[f"{k}_timed_free"] for r in rows) for k in ("raw", "shortcut", "smoothed")
                       + (("ompl",) if ompl else ())},
        "retimed_motions": {k: sum(r[f"{k}_retimed"] for r in rows) for k in ("raw", "shortcut", "smoothed")
                            + (("ompl",) if ompl else ())},
    }
    if ompl:
        out["ompl_over_raw_length"] = med(lambda r: r["ompl_length"] / r["raw_length"])
        out["smoothed_over_ompl_length"] = med(lambda r: r["smoothed_length"] / r["ompl_length"])
        out["shortcut_over_ompl_length"] = med(lambda r: r["shortcut_length"] / r["ompl_length"])
    return out


def run(args: argparse.Namespace) -> int:
    """`slrs bench motions`: see the module."""
    from slrs.spite.labels import Spite
    from slrs.workspace import load_workspace

    ws = load_workspace(args.scene)
    spite = Spite.build(ws)
    n = args.objects or len(ws.scene.object_names) or 3
    vmax, amax = arm_limits(ws, None, args.max_acceleration)
    mods = None
    reason = ""
    if args.ompl:
        got = _ompl()
        if isinstance(got, str):
            reason = got
        else:
            mods = got
    else:
        reason = "OMPL left out (--no-ompl)"
    rows: list[dict[str, Any]] = []
    unsolved = 0

    def summed() -> dict[str, Any]:
        s = summary(rows, mods is not None)
        s.update(scene=ws.scene.name, objects=n, unsolved=unsolved, velocity_limits=vmax.tolist(),
                 acceleration_limits=amax.tolist(), ompl=reason or "OMPL's PathSimplifier.simplifyMax")
        return s

    for i in range(args.plans):
        row = measure(ws, spite, n, args.seed + i, args.budget, vmax, amax, mods)
        if row is None:
            unsolved += 1
        else:
            rows.append(row)
        if args.out:  # after every plan, so a long run that is stopped keeps what it measured
            with open(args.out, "w") as f:
                json.dump({"summary": summed(), "rows": rows}, f)
    s = summed()
    if args.json:
        print(json.dumps({"summary": s, "rows": rows}))
        return 0
    print(f"motions of {len(rows)} plans on {ws.scene.name} ({n} objects; {unsolved} problems unsolved)")
    print(f"  joint-space length, median over plans: shortcut {s['shortcut_over_raw_length']:.3f}x raw, "
          f"smoothed {s['smoothed_over_raw_length']:.3f}x raw; no path can be shorter than the straight-line bound "
          f"{s['bound_over_raw_length']:.3f}x raw (the grasp approaches, and straight between their pre-grasps)")
    if mods is not None:
        print(f"  OMPL simplifyMax {s['ompl_over_raw_length']:.3f}x raw; smoothed / OMPL "
              f"{s['smoothed_over_ompl_length']:.3f}, shortcut / OMPL {s['shortcut_over_ompl_length']:.3f}")
    else:
        print(f"  OMPL: {reason}")
    d = s["median_duration_s"]
    print(f"  executed time (median s): raw at constant speed 0.5 rad/s {d['raw_constant_05_duration']:.2f}, at "
          f"the velocity limits without an acceleration limit {d['raw_constant_vlim_duration']:.2f}; timed within "
          f"the limits: raw {d['raw_duration']:.2f}, shortcut {d['shortcut_duration']:.2f}, smoothed "
          f"{d['smoothed_duration']:.2f}" + (f", OMPL {d['ompl_duration']:.2f}" if mods is not None else ""))
    print(f"  smoothed timed / raw timed {s['smoothed_duration_over_raw_timed']:.3f}, / raw at 0.5 rad/s "
          f"{s['smoothed_duration_over_raw_constant_05']:.3f} (medians of per-plan ratios)")
    t = s["median_s"]
    print("  planning time (median s): " + ", ".join(f"{k[:-2]} {v:.2f}" for k, v in t.items()))
    print(f"  re-checked free (continuous time, margin {ws.motion.margin} m): "
          + ", ".join(f"{k} {v}/{len(rows)}" for k, v in s["free"].items()))
    timed = ", ".join(f"{k} {v}/{len(rows)}" for k, v in s["timed_free"].items())
    retimed = ", ".join(f"{k} {v}" for k, v in s["retimed_motions"].items())
    print(f"  timed trajectories re-checked free: {timed} (motions re-timed with stops added: {retimed})")
    return 0
