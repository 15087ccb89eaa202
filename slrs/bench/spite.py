"""`slrs bench spite`: SPITE updates against exact re-validation and a DRM voxel map, on the same moves.

One run, one roadmap, one sequence of random object moves (whole-placement
jumps plus a few cm of jitter, so poses are off the grid):

- SPITE: a fresh build (timed), then per move the update time;
- exact re-validation: every edge re-checked with fcl against the moved object
  (on the first few moves: each takes about a second);
- DRM at several voxel sizes: build time (cached after the first run, the
  stored time is the one measured then), update time;
- label quality at a few arrangements: the false-unknown rate (unknown edges
  that an exact check at the roadmap resolution finds free), and soundness
  (valid edges that a dense exact check at resolution/4 finds colliding);
- a scaling table over PRM roadmaps of about 1k, 10k and 100k edges of the same scene.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from slrs.core import cache
from slrs.core.progress import ProgressFn, TqdmProgress, no_progress
from slrs.spite.drm import Drm, VoxelMap, build_voxel_map
from slrs.spite.labels import UNKNOWN, VALID, Spite
from slrs.spite.volumes import source_digest

JITTER = 0.02  # m, uniform in x and y around a placement
VOXELS = (0.02, 0.01, 0.005)  # m, DRM cell sizes (5 mm: ~10 min to build the first time, cached after)
EXACT_MOVES = 5  # moves timed for exact re-validation
QUALITY_EVERY = 50  # moves between label-quality checks
SCALING_SAMPLES = (150, 1_500, 15_000)  # plain-PRM samples for roadmaps of about 1k, 10k and 100k edges
SCALING_MOVES = 100


def random_moves(ws, names: list[str], moves: int, seed: int) -> tuple[dict[str, np.ndarray], list[tuple[str, np.ndarray]]]:
    """A start arrangement on distinct placements and `moves` (object, new centre) moves onto free placements."""
    rng = np.random.default_rng(seed)
    centres = ws.scene.object_centres()
    P = len(centres)
    at = dict(zip(names, rng.choice(P, len(names), replace=False)))
    start = {n: centres[p] for n, p in at.items()}
    out = []
    for _ in range(moves):
        n = names[rng.integers(len(names))]
        free = [p for p in range(P) if p not in at.values()]
        p = free[rng.integers(len(free))]
        at[n] = p
        out.append((n, centres[p] + np.array([*rng.uniform(-JITTER, JITTER, 2), 0.0])))
    return start, out


def drm_region(ws) -> np.ndarray:
    """Where objects can be: every placement's cylinder box, widened by the jitter and a margin."""
    boxes = np.stack([ws.scene.cylinder.aabb_at(c) for c in ws.scene.object_centres()])
    pad = JITTER + 0.01
    return np.stack([boxes[:, 0].min(0) - [pad, pad, 0.01], boxes[:, 1].max(0) + [pad, pad, 0.01]])


def load_or_build_drm(sp: Spite, ws, h: float, progress: ProgressFn) -> VoxelMap:
    """The voxel map at cell size h, from the cache when the volumes and region are unchanged."""
    region = drm_region(ws)
    key = cache.make_key(ws.key, source_digest(), "drm", f"{h:.5f}", np.round(region, 6).tobytes().hex())
    name = f"drm{int(round(h * 1000))}mm"
    d = cache.load(name, key)
    if d is not None:
        return VoxelMap(d["origin"], float(d["h"]), d["dims"], d["start"], d["elems"], float(d["build_s"]))
    vm = build_voxel_map(sp.vol, region, h, progress)
    cache.save(name, key, {"origin": vm.origin, "h": np.array(vm.h), "dims": vm.dims, "start": vm.start,
                           "elems": vm.elems, "build_s": np.array(vm.build_s)})
    return vm


def _exact_free(ws, edges: np.ndarray, objects: np.ndarray, resolution: float) -> np.ndarray:
    rm = ws.roadmap
    return ws.checker.edges_free(rm.nodes[rm.edges[edges, 0]], rm.nodes[rm.edges[edges, 1]], resolution,
                                 objects=objects, check_self=False, check_static=False)


def _ms(ts: list[float]) -> tuple[float, float]:
    a = np.asarray(ts) * 1e3
    return float(np.median(a)), float(np.percentile(a, 95))


def compare(ws, moves: int, seed: int, progress: ProgressFn) -> dict:
    """SPITE vs exact re-validation vs DRM on one roadmap and one move sequence."""
    t0 = time.perf_counter()
    sp = Spite.build(ws, progress=progress, use_cache=False)
    spite_build_s = time.perf_counter() - t0
    drms = {h: Drm(load_or_build_drm(sp, ws, h, progress), sp.E, sp.N, ws.scene.cylinder) for h in VOXELS}
    names = list(ws.scene.object_names) or ["obj0", "obj1", "obj2"]
    start, seq = random_moves(ws, names, moves, seed)
    for n, c in start.items():
        sp.add(n, c)
        for d in drms.values():
            d.add(n, c)
    t_sp: list[float] = []
    t_drm: dict[float, list[float]] = {h: [] for h in VOXELS}
    t_exact: list[float] = []
    quality = {"unknown": 0, "unknown_free": 0, "valid_checked": 0, "unsound": 0, "checks": 0,
               "drm_unknown": {h: 0 for h in VOXELS}, "drm_unknown_free": {h: 0 for h in VOXELS}}
    res = ws.roadmap.resolution
    for i, (n, c) in enumerate(seq):
        t = time.perf_counter()
        sp.update(n, c)
        t_sp.append(time.perf_counter() - t)
        for h, d in drms.items():
            t = time.perf_counter()
            d.update(n, c)
            t_drm[h].append(time.perf_counter() - t)
        if i < EXACT_MOVES:
            t = time.perf_counter()
            _exact_free(ws, np.arange(sp.E), c[None], res)
            t_exact.append(time.perf_counter() - t)
        if i % QUALITY_EVERY == QUALITY_EVERY - 1 or i == len(seq) - 1 and quality["checks"] == 0:
            _quality(ws, sp, drms, quality)
        progress("spite vs drm: moves", i + 1, len(seq))
    spm, spp = _ms(t_sp)
    boxes_s = spite_build_s - sp.vol.tree_s  # DRM voxelises the same boxes, so it pays for them too
    exm = _ms(t_exact)[0] if t_exact else float("nan")
    drm_rows = []
    for h, d in drms.items():
        m, p = _ms(t_drm[h])
        unk = quality["drm_unknown"][h]
        drm_rows.append({"voxel_m": h, "build_s": d.vmap.build_s, "update_ms_median": m, "update_ms_p95": p,
                         "entries": int(len(d.vmap.elems)), "cells": d.vmap.cells,
                         "false_unknown_rate": quality["drm_unknown_free"][h] / unk if unk else 0.0,
                         "unknown_edges": unk})
    fu = quality["unknown_free"] / quality["unknown"] if quality["unknown"] else 0.0
    # DRM sizes whose false-unknown rate is no better than SPITE's: the fair comparison points.
    fair = [r for r in drm_rows if r["false_unknown_rate"] >= fu] or drm_rows
    best = min(fair, key=lambda r: r["false_unknown_rate"])
    return {
        "scene": ws.scene.name, "edges": sp.E, "nodes": sp.N, "boxes": int(len(sp.vol.obb)),
        "tree_items": sp.vol.tree.size, "moves": len(seq),
        "spite_build_s": spite_build_s, "spite_update_ms_median": spm, "spite_update_ms_p95": spp,
        "exact_update_ms_median": exm, "exact_moves": len(t_exact),
        "speedup_vs_exact": exm / spm if spm else float("nan"),
        "drm_voxel_m": best["voxel_m"], "drm_build_s": best["build_s"] + boxes_s,
        "drm_voxelise_s": best["build_s"], "drm_update_ms_median": best["update_ms_median"],
        "drm_false_unknown_rate": best["false_unknown_rate"],
        "drm_build_over_spite": (best["build_s"] + boxes_s) / spite_build_s,
        "spite_update_over_drm": spm / best["update_ms_median"],
        "false_unknown_rate": fu, "unknown_edges": quality["unknown"],
        "quality_arrangements": quality["checks"], "valid_edges_dense_checked": quality["valid_checked"],
        "unsound_edges": quality["unsound"], "drm": drm_rows,
    }


def _quality(ws, sp: Spite, drms: dict[float, Drm], q: dict) -> None:
    """Exact truth for the current arrangement: unknown edges (SPITE's and every DRM's) at the roadmap
    resolution, and every SPITE-valid edge densely at resolution/4."""
    objs = np.stack(list(sp.objects.values()))
    lab = sp.edge_labels()
    res = ws.roadmap.resolution
    union = lab == UNKNOWN
    for d in drms.values():
        union |= d.edge_blocked()
    cand = np.nonzero(union)[0]
    free = np.zeros(sp.E, bool)
    free[cand] = _exact_free(ws, cand, objs, res)
    unk = lab == UNKNOWN
    q["unknown"] += int(unk.sum())
    q["unknown_free"] += int((free & unk).sum())
    for h, d in drms.items():
        b = d.edge_blocked()
        q["drm_unknown"][h] += int(b.sum())
        q["drm_unknown_free"][h] += int((free & b).sum())
    valid = np.nonzero(lab == VALID)[0]
    ok = _exact_free(ws, valid, objs, res / 4.0)
    q["valid_checked"] += len(valid)
    q["unsound"] += int((~ok).sum())
    q["checks"] += 1


# -- scaling --------------------------------------------------------------------------------------


def scaling_workspace(ws, samples: int, seed: int, progress: ProgressFn):
    """The scene's workspace with a plain PRM of `samples` shelf-free samples (k nearest, shelf-free edges)."""
    from scipy.spatial import cKDTree

    from slrs.grasping.grasps import sampling_bounds
    from slrs.roadmap.graph import Roadmap

    spec = ws.scene.planner
    key = cache.make_key(ws.key, "scaling-prm", str(samples), str(spec.k), str(seed))
    d = cache.load("scaling", key)
    if d is None:
        rng = np.random.default_rng(seed)
        lo, hi = sampling_bounds(ws.scene, ws.robot)
        got: list[np.ndarray] = []
        while sum(len(g) for g in got) < samples:
            Q = rng.uniform(lo, hi, (max(samples, 1000), len(lo)))
            got.append(Q[ws.checker.configs_free(Q)])
        nodes = np.vstack(got)[:samples]
        _, nbr = cKDTree(nodes).query(nodes, k=spec.k + 1)
        a = np.repeat(np.arange(len(nodes)), spec.k)
        b = nbr[:, 1:].ravel()
        pairs = np.unique(np.stack([np.minimum(a, b), np.maximum(a, b)], 1), axis=0)
        ok = np.zeros(len(pairs), bool)
        step = 2000
        for s in range(0, len(pairs), step):
            sl = slice(s, s + step)
            ok[sl] = ws.checker.edges_free(nodes[pairs[sl, 0]], nodes[pairs[sl, 1]], spec.resolution)
            progress(f"scaling PRM ({samples} samples): edges", min(s + step, len(pairs)), len(pairs))
        d = {"nodes": nodes, "edges": pairs[ok]}
        cache.save("scaling", key, d)
    none = np.zeros(0, int)
    rm = Roadmap(d["nodes"], d["edges"], np.zeros(len(d["nodes"]), int), none, none, 0, spec.resolution)
    return dataclasses.replace(ws, roadmap=rm, key=cache.make_key(key, "roadmap"))


def scaling(ws, seed: int, progress: ProgressFn, moves: int = SCALING_MOVES) -> list[dict]:
    """Update time against roadmap size, on plain PRMs of ~1k, ~10k and ~100k edges built the same way
    (the scene's own roadmap is denser around the grasps, so it would not compare)."""
    rows = []
    for samples in SCALING_SAMPLES:
        w = scaling_workspace(ws, samples, seed, progress)
        t = time.perf_counter()
        sp = Spite.build(w, progress=progress)
        load_s = time.perf_counter() - t
        names = ["obj0", "obj1", "obj2"]
        start, seq = random_moves(w, names, moves, seed)
        for n, c in start.items():
            sp.add(n, c)
        ts, blocked = [], []
        for n, c in seq:
            t = time.perf_counter()
            sp.update(n, c)
            ts.append(time.perf_counter() - t)
            blocked.append(sum(len(x) for x in sp.blocked(n)))
        m, p = _ms(ts)
        rows.append({"edges": sp.E, "nodes": sp.N, "boxes": int(len(sp.vol.obb)), "tree_items": sp.vol.tree.size,
                     "build_s": sp.build_s, "load_s": load_s, "cached": sp.cached,
                     "update_ms_median": m, "update_ms_p95": p, "blocked_per_update": float(np.mean(blocked)),
                     "unknown_share": float(np.mean(sp.edge_labels() == UNKNOWN))})
        del sp
    return rows


def run(args: argparse.Namespace) -> int:
    from slrs.roadmap.workspace import load_workspace

    progress = TqdmProgress(disable=args.json) if not args.json else no_progress
    ws = load_workspace(args.scene, progress=progress)
    res = compare(ws, args.moves, args.seed, progress)
    if args.scaling:
        res["scaling"] = scaling(ws, args.seed, progress)
        big, mid = res["scaling"][2], res["scaling"][1]
        res["scaling_update_growth"] = big["update_ms_median"] / mid["update_ms_median"]
        res["scaling_edge_growth"] = big["edges"] / mid["edges"]
    if args.json:
        print(json.dumps(res))
    else:
        _print(res)
    return 0


def _print(r: dict) -> None:
    print(f"scene {r['scene']}: {r['edges']} edges, {r['nodes']} nodes, {r['boxes']:,} swept boxes, "
          f"{r['tree_items']:,} tree items; {r['moves']} random moves")
    print(f"  SPITE build      {r['spite_build_s']:8.2f} s")
    print(f"  SPITE update     {r['spite_update_ms_median']:8.3f} ms median, {r['spite_update_ms_p95']:.3f} ms p95")
    print(f"  exact re-check   {r['exact_update_ms_median']:8.1f} ms median ({r['exact_moves']} moves)"
          f"  -> SPITE {r['speedup_vs_exact']:,.0f}x faster")
    print(f"  false unknowns   {r['false_unknown_rate']:8.1%} of {r['unknown_edges']} unknown edges "
          f"({r['quality_arrangements']} arrangements)")
    print(f"  unsound edges    {r['unsound_edges']:8d} of {r['valid_edges_dense_checked']} valid edges "
          "checked densely (resolution/4)")
    print("  DRM (same boxes, voxelised):")
    for d in r["drm"]:
        print(f"    {d['voxel_m'] * 100:4.1f} cm: voxelise {d['build_s']:7.1f} s, update {d['update_ms_median']:.3f} ms "
              f"median ({d['update_ms_p95']:.3f} p95), false unknowns {d['false_unknown_rate']:.1%}, "
              f"{d['entries']:,} entries")
    print(f"  vs DRM at {r['drm_voxel_m'] * 100:g} cm (the most accurate, still {r['drm_false_unknown_rate']:.1%} false "
          f"unknowns): SPITE update x{r['spite_update_over_drm']:.2f} of DRM's, DRM build "
          f"{r['drm_build_s']:.1f} s = {r['drm_build_over_spite']:.1f}x SPITE's")
    if "scaling" in r:
        print("  scaling (same scene, plain PRMs):")
        for s in r["scaling"]:
            print(f"    {s['edges']:7d} edges, {s['boxes']:>11,} boxes: build {s['build_s']:6.1f} s, "
                  f"update {s['update_ms_median']:.3f} ms median ({s['update_ms_p95']:.3f} p95), "
                  f"{s['blocked_per_update']:.0f} elements blocked per move")
        print(f"    {r['scaling_edge_growth']:.1f}x the edges -> {r['scaling_update_growth']:.2f}x the update time")
