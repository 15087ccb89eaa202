"""`slrs build`: build (or load from the cache) a scene's workspace and report it."""

from __future__ import annotations

import argparse
import json
import sys

from slrs.core.progress import TqdmProgress


def cmd_build(args: argparse.Namespace) -> int:
    from slrs.validity.srdf_check import SAMPLED_MOTIONS
    from slrs.workspace import load_workspace

    progress = TqdmProgress(disable=args.json)
    if args.explain:
        return _explain(args, progress)
    ws = load_workspace(args.scene, progress=progress, use_cache=not args.rebuild)
    s = ws.summary()
    if args.json:
        print(json.dumps(s))
    else:
        state = "loaded from cache" if s["cached"] else "built"
        print(f"scene {s['scene']}: roadmap {state} in {s['load_s']:.2f} s")
        print(f"  nodes {s['nodes']}, edges {s['edges']}, grasps {s['grasps']} "
              f"on {s['placements_grasped']}/{s['placements']} placements, connected: {s['connected']}")
        for c in s["srdf_pairs_in_contact"]:
            a, b = c["links"]
            where = (f"{c['edges']} of {SAMPLED_MOTIONS} random motions in the roadmap's joint box"
                     if c.get("found_on") == "sample" else f"{c['edges']} roadmap edges and {c['nodes']} nodes")
            print(f"  warning: the SRDF disables {a} vs {b}, but they touch on {where}: checked for self-contact",
                  file=sys.stderr)
        if s["held_joints"]:
            print("  held joints: " + ", ".join(f"{n} = {v:g}" for n, v in s["held_joints"].items()))
        g, sc = ws.grasps, ws.scene
        for k, name in enumerate(sc.shape_names):
            kind = "" if len(sc.shapes) == 1 else f" of shape {name} ({sc.shapes[k].describe()})"
            missing = sorted(set(sc.placement_names()) - {sc.placements[p].name for p in g.placement[g.shape == k]})
            if missing:
                print(f"  warning: no collision-free side grasp for objects{kind} on {', '.join(missing)}; "
                      "they cannot stand there in problems", file=sys.stderr)
                if g.why_missing is not None:
                    index = {p.name: p.index for p in sc.placements}
                    for name in missing:
                        print(f"    {name}: {g.why_missing[index[name], k]}", file=sys.stderr)
    return 0


def _explain(args: argparse.Namespace, progress: TqdmProgress) -> int:
    """`slrs build --explain`: the grasp search's account of every placement and shape, without the roadmap."""
    from slrs.grasping.grasps import explain_grasps, home_config
    from slrs.model.scene import load_scene
    from slrs.validity.collision import CollisionChecker
    from slrs.workspace import motion_checker, robot_for

    scene = load_scene(args.scene)
    robot = robot_for(scene)
    checker = CollisionChecker(robot, scene.statics, scene.shapes[0], scene.spec.robot.gripper_links,
                               home=home_config(scene, robot))
    report = explain_grasps(scene, robot, checker, motion_checker(scene, checker), progress)
    if args.json:
        print(json.dumps({"scene": scene.name, "grasp_yaws_frame": scene.planner.grasp_yaws_frame,
                          "placements": report}))
        return 0
    frame = "of the surface" if scene.planner.grasp_yaws_frame == "surface" else "world"
    with_grasp = len({r["placement"] for r in report if r["grasps"]})
    print(f"scene {scene.name}: grasps of {len(scene.placements)} placements x {len(scene.shapes)} shapes "
          f"(yaws in degrees, {frame}); {with_grasp}/{len(scene.placements)} placements have a grasp")
    for r in report:
        kind = "" if len(scene.shapes) == 1 else f" ({r['shape']})"
        if r["grasps"]:
            n = r["grasps"]
            yaws = ", ".join(f"{y:g}" for y in r["yaws_deg"])
            print(f"  {r['placement']}{kind}: {n} grasp{'s' if n > 1 else ''}, yaw {yaws}")
        else:
            print(f"  {r['placement']}{kind}: no grasp: {r['why_none']}")
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("build", help="build (or load) the grasps and PRM roadmap of a scene")
    p.add_argument("scene", nargs="?", default=None, help="scene file or bundled scene name (default shelf_3x6)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--rebuild", action="store_true", help="ignore the cache")
    p.add_argument("--explain", action="store_true",
                   help="report every placement's grasps, or why it has none (runs the grasp search, no roadmap)")
    p.set_defaults(func=cmd_build)
