"""`slrs bench fk`: batched numpy FK against yourdfpy, and exact edge-checking throughput."""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def _yourdfpy_fk(urdf_path: str, joint_names: list[str], links: list[str], Q: np.ndarray) -> np.ndarray:
    import yourdfpy

    from slrs.model.robot import resolve_uri

    u = yourdfpy.URDF.load(urdf_path, load_meshes=False, build_scene_graph=True,
                           filename_handler=lambda fname: str(resolve_uri(fname)))
    out = np.empty((len(Q), len(links), 4, 4))
    for i, q in enumerate(Q):
        u.update_cfg(dict(zip(joint_names, q)))
        for k, link in enumerate(links):
            out[i, k] = u.get_transform(link, u.base_link)
    return out


def run(args: argparse.Namespace) -> int:
    from slrs.grasping.grasps import sampling_bounds
    from slrs.workspace import load_workspace

    ws = load_workspace(args.scene)
    robot = ws.robot
    rng = np.random.default_rng(0)
    Q = rng.uniform(robot.lower, robot.upper, (args.configs, robot.dof))
    links = [b.link for b in robot.bodies]

    t = time.perf_counter()
    ours = robot.fk(Q, links)
    fk_s = time.perf_counter() - t
    t = time.perf_counter()
    ref = _yourdfpy_fk(str(robot.urdf_path), robot.joint_names, links, Q)
    ref_s = time.perf_counter() - t
    # yourdfpy reports poses relative to the URDF root; ours include the scene's base pose.
    err = float(np.abs(robot.base_pose @ ref - ours).max())

    lo, hi = sampling_bounds(ws.scene, robot)
    Qs = rng.uniform(lo, hi, (2000, robot.dof))
    t = time.perf_counter()
    free = ws.checker.configs_free(Qs)
    cfg_s = time.perf_counter() - t
    rm = ws.roadmap
    sel = rng.choice(len(rm.edges), min(1000, len(rm.edges)), replace=False)
    a, b = rm.nodes[rm.edges[sel, 0]], rm.nodes[rm.edges[sel, 1]]
    centres = ws.scene.object_centres()[rng.choice(len(ws.scene.placements), 3, replace=False)]
    t = time.perf_counter()
    ws.checker.edges_free(a, b, rm.resolution, objects=centres)
    edge_s = time.perf_counter() - t
    res = {
        "configs": args.configs,
        "fk_configs_per_s": args.configs / fk_s,
        "yourdfpy_configs_per_s": args.configs / ref_s,
        "fk_speedup": ref_s / fk_s,
        "fk_max_abs_error": err,
        "config_checks_per_s": len(Qs) / cfg_s,
        "free_fraction": float(free.mean()),
        "edge_checks_per_s": len(sel) / edge_s,
        "edge_resolution": rm.resolution,
    }
    if args.json:
        print(json.dumps(res))
    else:
        print(f"FK on {args.configs} configurations, {len(links)} links")
        print(f"  slrs numpy FK : {res['fk_configs_per_s']:>12,.0f} configs/s")
        print(f"  yourdfpy      : {res['yourdfpy_configs_per_s']:>12,.0f} configs/s")
        print(f"  speed-up      : {res['fk_speedup']:>12,.0f} x   (max |difference| {err:.1e})")
        print("Exact collision checking (fcl, with the OBB prefilter)")
        print(f"  configurations: {res['config_checks_per_s']:>12,.0f} /s  ({res['free_fraction']:.0%} free)")
        print(f"  roadmap edges : {res['edge_checks_per_s']:>12,.0f} /s  at resolution {rm.resolution} rad, 3 objects")
    return 0
