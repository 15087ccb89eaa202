"""`slrs plan`: solve one rearrangement problem, print the plan and its statistics, write the plan file."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slrs.cli.args import REACHABILITY_CHOICES, SEED, acceleration, count, seconds, speed
from slrs.rearrange.registry import ALGORITHMS, STRATEGIES, needs_spite, strategy_help

if TYPE_CHECKING:  # the command imports the planner when it runs, so `slrs --help` stays fast
    from slrs.rearrange.events import Plan, Stats
    from slrs.rearrange.problem import Problem
    from slrs.workspace import Workspace


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="solve one rearrangement problem with LRS or sLRS")
    p.add_argument("scene", nargs="?", default=None)
    p.add_argument("--seed", type=SEED, default=None, help="draw a random problem with this seed")
    p.add_argument("--objects", type=count(1, 64), default=None, help="number of objects for a random problem")
    p.add_argument("--start", nargs="+", default=None, help="start placements, one per object (e.g. r0c1 r1c3)")
    p.add_argument("--goal", nargs="+", default=None, help="goal placements, one per object")
    p.add_argument("--algorithm", choices=list(ALGORITHMS), default="slrs")
    p.add_argument("--strategy", choices=list(STRATEGIES), default="auto",
                   help=f"how objects get out of each other's way ({strategy_help()}; default auto)")
    p.add_argument("--reachability", choices=list(REACHABILITY_CHOICES), default=None,
                   help="reachability constraints: the whole approach (default of the scene files) or the "
                        "grasp configuration only (the paper's)")
    p.add_argument("--budget", type=seconds, default=60.0, help="time budget in seconds")
    p.add_argument("--max-expansions", type=count(1, 10**9), default=None, metavar="N",
                   help="also give up after N search expansions: a bound that, unlike the time budget, gives "
                        "the same answer on any machine")
    p.add_argument("--out", default=None, help="write the plan file (JSON) here")
    p.add_argument("--trajectory", default=None,
                   help="write the plan as a JointTrajectory-shaped JSON file (joint_names, points with positions, "
                        "velocities, accelerations, time_from_start) here, timed within the joint limits")
    p.add_argument("--joint-speed", type=speed, default=None,
                   help="cap every joint's speed (rad/s) when timing --trajectory (default: the URDF's velocity "
                        "limits)")
    p.add_argument("--max-acceleration", type=acceleration, default=None, metavar="RAD_S2",
                   help="cap every joint's acceleration (rad/s^2) when timing --trajectory, replacing the scene's "
                        "robot.max_acceleration (default 5) for joints whose URDF gives none")
    p.add_argument("--raw-motions", action="store_true",
                   help="report the roadmap's motions as found, without shortcutting and smoothing them")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_plan)


def _problem(ws: Workspace, args: argparse.Namespace) -> Problem:
    from slrs.rearrange.problem import (
        ProblemError,
        problem_from_names,
        problem_from_scene,
        random_problem,
    )

    if args.start is not None or args.goal is not None:
        if args.start is None or args.goal is None:
            raise ProblemError("--start and --goal must be given together")
        if args.objects is not None and args.objects != len(args.start):
            raise ProblemError(f"--objects {args.objects} does not match the {len(args.start)} --start placements")
        return problem_from_names(ws, args.start, args.goal)
    if args.seed is not None:
        n = args.objects if args.objects is not None else len(ws.scene.object_names) or 3
        return random_problem(ws, n, args.seed)
    return problem_from_scene(ws)


def _summary(plan: Plan) -> list[dict[str, Any]]:
    pname = plan.problem.scene.placement_names()
    return [{"object": plan.problem.names[a.obj], "from": pname[a.from_p], "to": pname[a.to_p],
             "waypoints": {m.kind: len(m.path) for m in a.motions}} for a in plan.actions]


def _print_stats(s: Stats) -> None:
    print(f"  reachability prunes {s.reachability_prunes}, motion prunes {s.motion_prunes}, "
          f"perturbations {s.perturbations}")
    print(f"  motion validations (exact edge checks) {s.motion_validations}, roadmap queries {s.roadmap_queries}, "
          f"expansions {s.expansions}, tree nodes {s.nodes}")
    print(f"  time {s.total_s:.2f} s (search {s.search_s:.2f} s, motion validation {s.motion_s:.2f} s)")
    print(f"  strategy {s.strategy}, reachability {s.reachability}; lower bound {s.lower_bound} actions "
          f"({s.objects_to_move} objects to move)")
    if s.postprocessed:
        print(f"  motions shortcut and smoothed: joint-space length {s.raw_motion_length:.2f} -> "
              f"{s.motion_length:.2f} rad, {s.postprocess_checks} segments checked in continuous time, "
              f"{s.postprocess_s:.2f} s (not in the time above)")


def cmd_plan(args: argparse.Namespace) -> int:
    """`slrs plan`: solve one problem, print the plan and statistics, optionally write the plan file.

    Exit 0 with a plan, 1 without one (out of budget), 2 for bad input.
    """
    from slrs.core.progress import TqdmProgress
    from slrs.model.plan_format import parse_plan
    from slrs.rearrange.events import Failed, Solved
    from slrs.rearrange.plan_file import plan_to_dict, save_plan, save_trajectory
    from slrs.rearrange.solver import Solver
    from slrs.rearrange.timing import arm_limits, checked_trajectory
    from slrs.validity.plan_check import check_plan
    from slrs.workspace import load_workspace

    progress = TqdmProgress(disable=args.json)
    ws = load_workspace(args.scene, progress=progress)
    problem = _problem(ws, args)
    spite = None
    strategy = getattr(args, "strategy", "auto")
    if needs_spite(args.algorithm, strategy):
        from slrs.spite.labels import Spite

        spite = Spite.build(ws, progress=progress)
    solver = Solver(ws, problem, args.algorithm, args.budget, seed=args.seed or 0, spite=spite,
                    strategy=strategy, reachability=getattr(args, "reachability", None),
                    max_expansions=getattr(args, "max_expansions", None),
                    postprocess=not getattr(args, "raw_motions", False))
    end = solver.run()
    out = None
    trajectory = None
    duration = None
    if isinstance(end, Solved):
        folder = Path(args.out).parent if args.out else None
        data = plan_to_dict(ws, end.plan, end.stats, folder)
        replay = check_plan(parse_plan(data), base_dir=folder)
        if replay:
            end = Failed("the plan failed the replay check: " + "; ".join(replay[:3]), end.stats, end.t)
        else:
            if args.out:
                out = save_plan(args.out, ws, end.plan, end.stats)
            if getattr(args, "trajectory", None):
                # Re-checked; a motion whose blends pass a hair outside the margin stops at every corner.
                traj, traj_errors = checked_trajectory(ws, end.plan, data,
                                                       *arm_limits(ws, getattr(args, "joint_speed", None),
                                                                   getattr(args, "max_acceleration", None)))
                if traj_errors:
                    end = Failed("the timed trajectory failed its check: " + "; ".join(traj_errors[:3]),
                                 end.stats, end.t)
                if isinstance(end, Solved):
                    trajectory = save_trajectory(args.trajectory, traj)
                    duration = traj["duration"]
    solved = isinstance(end, Solved)
    if args.json:
        print(json.dumps({"solved": solved, "reason": "" if isinstance(end, Solved) else end.reason,
                          "problem": problem.to_dict(), "algorithm": args.algorithm, "stats": end.stats.to_dict(),
                          "actions": _summary(end.plan) if isinstance(end, Solved) else [],
                          "out": str(out) if out else None,
                          "trajectory": str(trajectory) if trajectory else None,
                          "trajectory_duration": duration}))
        return 0 if solved else 1
    ran = solver.strategy.value if strategy == "auto" else strategy
    print(f"{args.algorithm.upper()} ({ran}{', the auto default' if strategy == 'auto' else ''}) on "
          f"{ws.scene.name}: {problem.describe()}")
    if isinstance(end, Solved):
        print(f"plan with {len(end.plan.actions)} actions:")
        for i, a in enumerate(_summary(end.plan), 1):
            wp = ", ".join(f"{k} {v}" for k, v in a["waypoints"].items())
            print(f"  {i}. {a['object']}: {a['from']} -> {a['to']}  (waypoints: {wp})")
    else:
        print(f"no plan: {end.reason}")
    _print_stats(end.stats)
    if out:
        print(f"plan written to {out} (replayed free in continuous time, safety margin {ws.motion.margin} m)")
    if trajectory:
        print(f"joint trajectory written to {trajectory}: executes in {duration:.2f} s within the joint velocity "
              f"and acceleration limits (re-checked free in continuous time)")
    return 0 if solved else 1
