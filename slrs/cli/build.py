"""`slrs build`: build (or load from the cache) a scene's workspace and report it."""

from __future__ import annotations

import argparse
import json
import sys

from slrs.core.progress import TqdmProgress


def cmd_build(args: argparse.Namespace) -> int:
    from slrs.workspace import load_workspace

    progress = TqdmProgress(disable=args.json)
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
            print(f"  warning: the SRDF disables {a} vs {b}, but they touch on {c['edges']} roadmap edges and "
                  f"{c['nodes']} nodes: checked for self-contact", file=sys.stderr)
        if s["held_joints"]:
            print("  held joints: " + ", ".join(f"{n} = {v:g}" for n, v in s["held_joints"].items()))
        g, sc = ws.grasps, ws.scene
        for k, name in enumerate(sc.shape_names):
            kind = "" if len(sc.shapes) == 1 else f" of shape {name} ({sc.shapes[k].describe()})"
            missing = sorted(set(sc.placement_names()) - {sc.placements[p].name for p in g.placement[g.shape == k]})
            if missing:
                print(f"  warning: no collision-free side grasp for objects{kind} on {', '.join(missing)}; "
                      "they cannot stand there in problems", file=sys.stderr)
    return 0


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("build", help="build (or load) the grasps and PRM roadmap of a scene")
    p.add_argument("scene", nargs="?", default=None, help="scene file or bundled scene name (default shelf_3x6)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--rebuild", action="store_true", help="ignore the cache")
    p.set_defaults(func=cmd_build)
