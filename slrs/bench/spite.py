"""`slrs bench spite`: SPITE updates against re-validating every edge and a DRM voxel map, on the same moves.

One run, one roadmap, one sequence of random object moves (whole-placement
jumps plus a few cm of jitter, so poses are off the grid):

- SPITE: a fresh build (timed), then per move the update time;
- sampled re-validation: every edge re-checked with fcl against the moved object at samples the
  roadmap resolution apart (on the first few moves: each takes about a second; the JSON keys keep
  their old name `exact_update_ms_median`, though the check is sampled, not exact);
- DRM at several voxel sizes: build time (cached after the first run, the
  stored time is the one measured then), update time;
- label quality at a few arrangements, against the planner's own notion of free (the truth):
  a roadmap edge is free when its whole straight motion keeps the scene's safety margin
  from every object, in continuous time (ws.motion, asked exactly as the planner asks it:
  slrs.roadmap.lazy.EdgeValidator). The false-unknown rate is the share of unknown edges the
  truth finds free; an edge labelled valid that the truth finds not free is unsound. SPITE and
  every DRM are judged by the same truth, and both keep the margin (SPITE grows every object
  box by it, the DRM voxelises the grown box), as they must to be sound for that planner;
- the same false-unknown rates against the bench's earlier truth, a sampled fcl check at the
  roadmap resolution with no margin (keys ending in `_sampled_no_margin`), so runs stay
  comparable with earlier ones;
- a scaling table over PRM roadmaps of about 1k, 10k and 100k edges of the same scene.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from slrs.bench.drm import Drm, VoxelMap, build_voxel_map
from slrs.core import cache
from slrs.core.progress import ProgressFn, TqdmProgress, no_progress
from slrs.grasping.grasps import sampling_bounds
from slrs.roadmap.graph import Roadmap
from slrs.roadmap.lazy import EdgeValidator
from slrs.spite import kernel
from slrs.spite.kernel import ENGINE, packed_nbytes
from slrs.spite.labels import INVALID, UNKNOWN, VALID, Spite
from slrs.spite.volumes import CHUNK, SUBSTEPS, volumes_key
from slrs.workspace import load_workspace

# The code that decides a voxel map besides the boxes it voxelises (hashed as arrays): the voxeliser, the
# geometry it tests with and SPITE's kernel, whose separating-axis test the compiled voxeliser inlines.
DRM_SOURCES = ("slrs.bench.drm", "slrs.geometry", "slrs.spite.kernel")

JITTER = 0.02  # m, uniform in x and y around a placement
VOXELS = (0.02, 0.01, 0.005)  # m, DRM cell sizes (5 mm: ~10 min to build the first time, cached after)
EXACT_MOVES = 5  # moves timed for the sampled re-validation of every edge
NUMPY_MOVES = 50  # moves timed with the numpy fallback engine
QUALITY_EVERY = 50  # moves between label-quality checks
SCALING_SAMPLES = (150, 1_500, 17_000)  # plain-PRM samples for roadmaps of about 1k, 10k and 100k edges
SCALING_MOVES = 100


def random_moves(ws, names: list[str], moves: int,
                 seed: int) -> tuple[dict[str, np.ndarray], list[tuple[str, np.ndarray]]]:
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


def drm_key(vol, h: float, region: np.ndarray) -> str:
    """What decides a voxel map: the boxes it voxelises (the volumes' arrays themselves, so a change to how
    volumes are built that leaves the boxes alone keeps minutes of DRM), the cell size, the region and the
    source of DRM_SOURCES."""
    code = cache.source_digest(*DRM_SOURCES)
    boxes = cache.array_digest(vol.origin, vol.offset, vol.quat, vol.extra, vol.base, vol.unit, vol.chunk_start,
                               vol.chunk_stop, vol.chunk_elem, vol.samples, vol.parts, vol.centre_unit)
    return cache.make_key("drm", code, boxes, f"{h:.5f}", cache.array_digest(np.round(region, 6)))


def load_or_build_drm(sp: Spite, ws, h: float, progress: ProgressFn) -> VoxelMap:
    """The voxel map at cell size h, from the cache when the volumes and region are unchanged."""
    region = drm_region(ws)
    key = drm_key(sp.vol, h, region)
    name = f"drm{int(round(h * 1000))}mm"
    d = cache.load(name, key)
    if d is not None:
        return VoxelMap(d["origin"], float(d["h"]), d["dims"], d["start"], d["elems"], float(d["build_s"]))
    vm = build_voxel_map(sp.vol, region, h, progress)
    cache.save(name, key, {"origin": vm.origin, "h": np.array(vm.h), "dims": vm.dims, "start": vm.start,
                           "elems": vm.elems, "build_s": np.array(vm.build_s)})
    return vm


def truth_name(ws) -> str:
    """What the bench's truth is, for its output."""
    return f"continuous, margin {ws.motion.margin * 1000:g} mm"


def _truth_free(validator: EdgeValidator, edges: np.ndarray, objects: np.ndarray,
                held: bool = False) -> np.ndarray:
    """The planner's own answer for roadmap edges among `objects` (carrying ws.held if `held`): the whole
    straight motion keeps the safety margin, in continuous time (ws.motion through the EdgeValidator, which
    remembers every (edge, object) answer, so arrangements sharing an object placement share its checks)."""
    if len(edges) == 0:
        return np.ones(0, bool)
    return validator.edges_free(np.asarray(edges, np.int64), objects, held)


def _sampled_free(ws, edges: np.ndarray, objects: np.ndarray, resolution: float) -> np.ndarray:
    """The earlier truth: fcl at samples `resolution` apart, no margin (a sampled check, kept for comparison)."""
    rm = ws.roadmap
    return ws.checker.edges_free(rm.nodes[rm.edges[edges, 0]], rm.nodes[rm.edges[edges, 1]], resolution,
                                 objects=objects, check_self=False, check_static=False)


def _ms(ts: list[float]) -> tuple[float, float]:
    a = np.asarray(ts) * 1e3
    return float(np.median(a)), float(np.percentile(a, 95))


def compare(ws, moves: int, seed: int, progress: ProgressFn) -> dict:
    """SPITE vs sampled re-validation of every edge vs DRM on one roadmap and one move sequence."""
    t0 = time.perf_counter()
    sp = Spite.build(ws, progress=progress, use_cache=False)
    spite_build_s = time.perf_counter() - t0
    margin = ws.motion.margin
    drms = {h: Drm(load_or_build_drm(sp, ws, h, progress), sp.E, sp.N, ws.scene.cylinder, margin) for h in VOXELS}
    names = list(ws.scene.object_names) or ["obj0", "obj1", "obj2"]
    start, seq = random_moves(ws, names, moves, seed)
    for n, c in start.items():
        sp.add(n, c)
        for d in drms.values():
            d.add(n, c)
    t_sp: list[float] = []
    t_drm: dict[float, list[float]] = {h: [] for h in VOXELS}
    t_exact: list[float] = []
    per_drm = ("drm_unknown", "drm_unknown_free", "drm_unknown_free_sampled", "drm_valid_checked", "drm_unsound")
    quality: dict[str, Any] = {"unknown": 0, "unknown_free": 0, "unknown_free_sampled": 0, "valid_checked": 0,
                               "unsound": 0, "checks": 0, "held_unknown": 0, "held_colliding": 0,
                               "held_colliding_sampled": 0, "held_edges": 0, "arrangements": [],
                               "validator": EdgeValidator(ws), **{k: {h: 0 for h in VOXELS} for k in per_drm}}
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
            _sampled_free(ws, np.arange(sp.E), c[None], res)
            t_exact.append(time.perf_counter() - t)
        if i % QUALITY_EVERY == QUALITY_EVERY - 1 or i == len(seq) - 1 and quality["checks"] == 0:
            _quality(ws, sp, drms, quality)
            quality["arrangements"].append({k: v.copy() for k, v in sp.objects.items()})
        progress("spite vs drm: moves", i + 1, len(seq))
    spm, spp = _ms(t_sp)
    numpy_ms = _numpy_engine_ms(ws, sp, start, seq[:NUMPY_MOVES])
    boxes_s = spite_build_s - sp.vol.tree_s  # DRM voxelises the same boxes, so it pays for them too
    exm = _ms(t_exact)[0] if t_exact else float("nan")
    drm_rows = []
    for h, d in drms.items():
        m, p = _ms(t_drm[h])
        unk = quality["drm_unknown"][h]
        drm_rows.append({"voxel_m": h, "build_s": d.vmap.build_s, "update_ms_median": m, "update_ms_p95": p,
                         "entries": int(len(d.vmap.elems)), "cells": d.vmap.cells,
                         "map_bytes": int(d.vmap.elems.nbytes + d.vmap.start.nbytes),
                         "false_unknown_rate": quality["drm_unknown_free"][h] / unk if unk else 0.0,
                         "unknown_edges": unk, "margin_m": d.margin,
                         "unsound_edges": quality["drm_unsound"][h],
                         "valid_edges_checked": quality["drm_valid_checked"][h],
                         "false_unknown_rate_sampled_no_margin":
                             quality["drm_unknown_free_sampled"][h] / unk if unk else 0.0})
    fu = quality["unknown_free"] / quality["unknown"] if quality["unknown"] else 0.0
    fu_sampled = quality["unknown_free_sampled"] / quality["unknown"] if quality["unknown"] else 0.0
    # DRM sizes whose false-unknown rate is no better than SPITE's: the fair comparison points.
    fair = [r for r in drm_rows if r["false_unknown_rate"] >= fu] or drm_rows
    best = min(fair, key=lambda r: r["false_unknown_rate"])
    return {
        "scene": ws.scene.name, "edges": sp.E, "nodes": sp.N, "boxes": sp.vol.boxes_count,
        "tree_items": sp.vol.tree.size, "moves": len(seq),
        "spite_build_s": spite_build_s, "spite_update_ms_median": spm, "spite_update_ms_p95": spp,
        "exact_update_ms_median": exm, "exact_moves": len(t_exact),
        "speedup_vs_exact": exm / spm if spm else float("nan"),
        "drm_voxel_m": best["voxel_m"], "drm_build_s": best["build_s"] + boxes_s,
        "drm_voxelise_s": best["build_s"], "drm_update_ms_median": best["update_ms_median"],
        "drm_false_unknown_rate": best["false_unknown_rate"],
        "drm_build_over_spite": (best["build_s"] + boxes_s) / spite_build_s,
        "spite_update_over_drm": spm / best["update_ms_median"],
        "truth": truth_name(ws), "margin_m": margin, "false_unknown_rate_sampled_no_margin": fu_sampled,
        "false_unknown_rate": fu, "unknown_edges": quality["unknown"],
        "quality_arrangements": quality["checks"], "valid_edges_dense_checked": quality["valid_checked"],
        "unsound_edges": quality["unsound"], "drm": drm_rows,
        "engine": ENGINE, "spite_numpy_update_ms_median": numpy_ms,
        "volumes_bytes": sp.vol.nbytes, "bytes_per_edge": sp.vol.nbytes / max(sp.E, 1),
        "kernel_bytes": packed_nbytes(sp.vol),
        "held_unknown_share": quality["held_unknown"] / max(quality["held_edges"], 1),
        "held_true_collision_share": quality["held_colliding"] / max(quality["held_edges"], 1),
        "held_true_collision_share_sampled_no_margin":
            quality["held_colliding_sampled"] / max(quality["held_edges"], 1),
        "drm_unsound_edges": sum(r["unsound_edges"] for r in drm_rows),
        "held_static": {"free": int(np.sum(sp.vol.held_static[:sp.E] == 0)),
                        "unknown": int(np.sum(sp.vol.held_static[:sp.E] == 1)),
                        "colliding": int(np.sum(sp.vol.held_static[:sp.E] == 2))},
        "spite_faster_than_every_drm": all(spm < r["update_ms_median"] for r in drm_rows),
        "spite_sharper_than_every_drm": all(fu < r["false_unknown_rate"] for r in drm_rows),
        "_arrangements": quality["arrangements"], "_validator": quality["validator"],
    }


def _numpy_engine_ms(ws, sp: Spite, start: dict, seq: list) -> float:
    """Median update time of the numpy fallback engine on the first moves (same volumes, same labels)."""
    fresh = Spite(ws, sp.vol, 0.0, True)
    fresh.set_arrangement(start)
    saved, kernel.ENGINE = kernel.ENGINE, "numpy"
    try:
        ts = []
        for n, c in seq:
            t = time.perf_counter()
            fresh.update(n, c)
            ts.append(time.perf_counter() - t)
    finally:
        kernel.ENGINE = saved
    return _ms(ts)[0]


def _quality(ws, sp: Spite, drms: dict[float, Drm], q: dict) -> None:
    """The truth (continuous time, safety margin: `_truth_free`) for the current arrangement: on every edge
    SPITE or a DRM leaves unknown (false unknowns), and on every edge SPITE or a DRM calls valid (soundness);
    the earlier sampled no-margin truth on the unknown ones too; and, carrying ws.held, on SPITE's unknown edges."""
    objs = np.stack(list(sp.objects.values()))
    val: EdgeValidator = q["validator"]
    lab = sp.edge_labels()
    res = ws.roadmap.resolution
    blocked = {h: d.edge_blocked() for h, d in drms.items()}
    unk = lab == UNKNOWN
    union = unk.copy()
    for b in blocked.values():
        union |= b
    cand = np.nonzero(union)[0]
    truth = np.ones(sp.E, bool)  # filled below wherever some label depends on it
    truth[cand] = _truth_free(val, cand, objs)
    sampled = np.zeros(sp.E, bool)
    sampled[cand] = _sampled_free(ws, cand, objs, res)
    q["unknown"] += int(unk.sum())
    q["unknown_free"] += int((truth & unk).sum())
    q["unknown_free_sampled"] += int((sampled & unk).sum())
    for h, b in blocked.items():
        q["drm_unknown"][h] += int(b.sum())
        q["drm_unknown_free"][h] += int((truth & b).sum())
        q["drm_unknown_free_sampled"][h] += int((sampled & b).sum())
    # Soundness: every edge SPITE or a DRM calls valid, against the same truth (a SPITE-valid edge a DRM
    # blocks was asked above already).
    valid = lab == VALID
    said_free = valid.copy()
    for b in blocked.values():
        said_free |= ~b
    todo = np.nonzero(said_free & ~union)[0]
    truth[todo] = _truth_free(val, todo, objs)
    q["valid_checked"] += int(valid.sum())
    q["unsound"] += int((valid & ~truth).sum())
    for h, b in blocked.items():
        q["drm_valid_checked"][h] += int((~b).sum())
        q["drm_unsound"][h] += int((~b & ~truth).sum())
    q["checks"] += 1
    # Carrying the held object: unknown edges, and edges that truly collide (INVALID ones: ws.motion refused the
    # held object against the statics or the arm at build time; VALID ones are free by construction; the
    # UNKNOWN ones are asked here).
    hl = sp.edge_labels(held=True)
    hu = np.nonzero(hl == UNKNOWN)[0]
    hfree = _truth_free(val, hu, objs, held=True)
    rm = ws.roadmap
    hsampled = ws.checker.edges_free(rm.nodes[rm.edges[hu, 0]], rm.nodes[rm.edges[hu, 1]], res, objects=objs,
                                     held=ws.held)
    q["held_unknown"] += len(hu)
    q["held_colliding"] += int((~hfree).sum() + (hl == INVALID).sum())
    q["held_colliding_sampled"] += int((~hsampled).sum() + (hl == INVALID).sum())
    q["held_edges"] += sp.E


# -- trade-off ------------------------------------------------------------------------------------

TRADEOFF_SUBSTEPS = (1, 2, 4)  # volume samples per roadmap-resolution step


def tradeoff(ws, res: dict, moves: int, seed: int, progress: ProgressFn) -> list[dict]:
    """False-unknown rate vs update time vs memory for SPITE at several volume sample densities, on the
    moves and label-quality arrangements of `res` (the DRM rows of `res` are the other points of the plot),
    against the same truth as `compare` (its validator, so answers it already has are not asked again)."""
    names = list(ws.scene.object_names) or ["obj0", "obj1", "obj2"]
    start, seq = random_moves(ws, names, moves, seed)
    sampled: list[dict[int, bool]] = [{} for _ in res["_arrangements"]]  # the earlier truth, per arrangement
    rows = []
    for sub in TRADEOFF_SUBSTEPS:
        sp = Spite.build(ws, progress=progress, substeps=sub)
        sp.set_arrangement(start)
        ts = []
        for n, c in seq:
            t = time.perf_counter()
            sp.update(n, c)
            ts.append(time.perf_counter() - t)
        unknown = free = free_sampled = 0
        for arr, known in zip(res["_arrangements"], sampled):
            sp.set_arrangement(arr)
            cand = np.nonzero(sp.edge_labels() == UNKNOWN)[0]
            objs = np.stack(list(arr.values()))
            todo = np.array([e for e in cand if e not in known], dtype=int)
            if len(todo):
                known.update(zip(todo.tolist(), _sampled_free(ws, todo, objs, ws.roadmap.resolution).tolist()))
            unknown += len(cand)
            free += int(_truth_free(res["_validator"], cand, objs).sum())
            free_sampled += sum(known[e] for e in cand.tolist())
        m, p = _ms(ts)
        rows.append({"substeps": sub, "boxes": sp.vol.boxes_count, "volumes_bytes": sp.vol.nbytes,
                     "bytes_per_edge": sp.vol.nbytes / max(sp.E, 1), "update_ms_median": m, "update_ms_p95": p,
                     "false_unknown_rate": free / unknown if unknown else 0.0, "build_s": sp.build_s,
                     "false_unknown_rate_sampled_no_margin": free_sampled / unknown if unknown else 0.0})
        progress("spite: trade-off", len(rows), len(TRADEOFF_SUBSTEPS))
        del sp
    return rows


def plot_tradeoff(res: dict, path) -> None:
    """The trade-off as a PNG: false-unknown rate against update time, and against memory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.2))
    sp_rows = res["tradeoff"]
    for ax, key, scale, label in ((a, "update_ms_median", 1.0, "update time, median (ms)"),
                                  (b, "bytes", 1e-6, "memory (MB)")):
        xs = [r[key] if key != "bytes" else r["volumes_bytes"] * scale for r in sp_rows]
        ax.plot(xs, [100 * r["false_unknown_rate"] for r in sp_rows], "o-", color="tab:blue", label="SPITE")
        for x, r in zip(xs, sp_rows):
            ax.annotate(f"{r['substeps']} sub", (x, 100 * r["false_unknown_rate"]), textcoords="offset points",
                        xytext=(4, 4), fontsize=8)
        dx = [d[key] if key != "bytes" else d["map_bytes"] * scale for d in res["drm"]]
        ax.plot(dx, [100 * d["false_unknown_rate"] for d in res["drm"]], "s--", color="tab:red", label="DRM")
        if key == "update_ms_median":  # the trade-off times SPITE alone; the DRMs share a loop with SPITE
            ax.plot([res["spite_update_ms_median"]], [100 * res["false_unknown_rate"]], "D", color="tab:green",
                    label=f"SPITE, {SUBSTEPS} sub, in the DRMs' loop")
        for x, d in zip(dx, res["drm"]):
            ax.annotate(f"{d['voxel_m'] * 100:g} cm", (x, 100 * d["false_unknown_rate"]), textcoords="offset points",
                        xytext=(4, -10), fontsize=8)
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_xlabel(label)
        ax.set_ylabel("false unknowns (% of unknown edges)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    a.set_title("accuracy vs update time")
    b.set_title("accuracy vs memory (DRM: map only)")
    fig.suptitle(f"{res['scene']}: {res['edges']} edges, {res['moves']} moves, engine {res['engine']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- scaling --------------------------------------------------------------------------------------


def scaling_workspace(ws, samples: int, seed: int, progress: ProgressFn):
    """The scene's workspace with a plain PRM of `samples` shelf-free samples (k nearest, shelf-free edges)."""
    from scipy.spatial import cKDTree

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


def _file_bytes(ws) -> int:
    """Size on disk of the workspace's cached volumes file (0 if not cached)."""

    p = cache.path_for("spite", volumes_key(ws, CHUNK, SUBSTEPS))
    return p.stat().st_size if p.is_file() else 0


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
        rows.append({"edges": sp.E, "nodes": sp.N, "boxes": sp.vol.boxes_count, "tree_items": sp.vol.tree.size,
                     "volumes_bytes": sp.vol.nbytes, "bytes_per_edge": sp.vol.nbytes / max(sp.E, 1),
                     "kernel_bytes": packed_nbytes(sp.vol), "cache_file_bytes": _file_bytes(w),
                     "build_s": sp.build_s, "load_s": load_s, "cached": sp.cached,
                     "update_ms_median": m, "update_ms_p95": p, "blocked_per_update": float(np.mean(blocked)),
                     "unknown_share": float(np.mean(sp.edge_labels() == UNKNOWN))})
        del sp
    return rows


def run(args: argparse.Namespace) -> int:
    progress = TqdmProgress(disable=args.json) if not args.json else no_progress
    ws = load_workspace(args.scene, progress=progress)
    res = compare(ws, args.moves, args.seed, progress)
    if getattr(args, "tradeoff", True):
        res["tradeoff"] = tradeoff(ws, res, args.moves, args.seed, progress)
    res.pop("_arrangements")
    res.pop("_validator")
    if args.scaling:
        res["scaling"] = scaling(ws, args.seed, progress)
        big, mid = res["scaling"][2], res["scaling"][1]
        res["scaling_update_growth"] = big["update_ms_median"] / mid["update_ms_median"]
        res["scaling_edge_growth"] = big["edges"] / mid["edges"]
    res["targets"] = targets(res)
    if getattr(args, "out", None):
        from pathlib import Path

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "spite.json").write_text(json.dumps(res, indent=1))
        if "tradeoff" in res:
            plot_tradeoff(res, out / "spite_tradeoff.png")
    if args.json:
        print(json.dumps(res))
    else:
        _print(res)
    return 0


TARGET_MEDIAN_MS, TARGET_P95_MS, TARGET_SCALING_MS = 0.25, 1.0, 0.5
TARGET_FALSE_UNKNOWN, TARGET_HELD_RATIO = 0.15, 1.5


def targets(r: dict) -> dict[str, bool]:
    """The speed, sharpness and soundness targets SPITE is held to, each checked on this run's numbers
    (the scaling one only when the run has a ~100k-edge roadmap)."""
    out = {
        "update_median_le_0.25ms": r["spite_update_ms_median"] <= TARGET_MEDIAN_MS,
        "update_p95_le_1ms": r["spite_update_ms_p95"] <= TARGET_P95_MS,
        "faster_than_every_drm": r["spite_faster_than_every_drm"],
        "false_unknowns_le_15pct": r["false_unknown_rate"] <= TARGET_FALSE_UNKNOWN,
        "sharper_than_every_drm": r["spite_sharper_than_every_drm"],
        "held_unknown_le_1.5x_true": r["held_unknown_share"] <= TARGET_HELD_RATIO * r["held_true_collision_share"],
        "no_unsound_edges": r["unsound_edges"] == 0,
    }
    big = [s for s in r.get("scaling", []) if s["edges"] >= 90_000]
    if big:
        out["scaling_100k_le_0.5ms"] = all(s["update_ms_median"] <= TARGET_SCALING_MS for s in big)
    return out


def _print_table(r: dict, key: str, title: str, line: Callable[[dict], str]) -> None:
    """A titled block of one line per row of r[key], if the run measured it."""
    if key in r:
        print(f"  {title}:")
        for row in r[key]:
            print("    " + line(row))


def _print(r: dict) -> None:
    print(f"scene {r['scene']}: {r['edges']} edges, {r['nodes']} nodes, {r['boxes']:,} swept boxes, "
          f"{r['tree_items']:,} tree items; {r['moves']} random moves")
    print(f"  SPITE build      {r['spite_build_s']:8.2f} s")
    print(f"  SPITE update     {r['spite_update_ms_median']:8.3f} ms median, {r['spite_update_ms_p95']:.3f} ms p95")
    print(f"  sampled re-check {r['exact_update_ms_median']:8.1f} ms median ({r['exact_moves']} moves)"
          f"  -> SPITE {r['speedup_vs_exact']:,.0f}x faster")
    print(f"  truth            {r.get('truth', 'sampled, no margin')} (ws.motion, as the planner asks it)")
    print(f"  false unknowns   {r['false_unknown_rate']:8.1%} of {r['unknown_edges']} unknown edges "
          f"({r['quality_arrangements']} arrangements; "
          f"{r.get('false_unknown_rate_sampled_no_margin', float('nan')):.1%} against a sampled no-margin check)")
    print(f"  unsound edges    {r['unsound_edges']:8d} of {r['valid_edges_dense_checked']} valid edges checked")
    print("  DRM (same boxes, voxelised; objects grown by the same margin):")
    for d in r["drm"]:
        print(f"    {d['voxel_m'] * 100:4.1f} cm: voxelise {d['build_s']:7.1f} s, "
              f"update {d['update_ms_median']:.3f} ms median ({d['update_ms_p95']:.3f} p95), "
              f"false unknowns {d['false_unknown_rate']:.1%} "
              f"({d.get('false_unknown_rate_sampled_no_margin', float('nan')):.1%} sampled, no margin), "
              f"unsound {d.get('unsound_edges', 0)} of {d.get('valid_edges_checked', 0)}, {d['entries']:,} entries")
    print(f"  vs DRM at {r['drm_voxel_m'] * 100:g} cm (the most accurate, "
          f"still {r['drm_false_unknown_rate']:.1%} false unknowns): "
          f"SPITE update x{r['spite_update_over_drm']:.2f} of DRM's, DRM build "
          f"{r['drm_build_s']:.1f} s = {r['drm_build_over_spite']:.1f}x SPITE's")
    print(f"  numpy fallback   {r['spite_numpy_update_ms_median']:8.3f} ms median (engine {r['engine']} above)")
    print(f"  engine {r['engine']}; volumes {r['volumes_bytes'] / 1e6:.1f} MB "
          f"= {r['bytes_per_edge']:,.0f} bytes per edge (+{r.get('kernel_bytes', 0) / 1e6:.1f} MB in memory: the "
          "compiled kernel's packed copy)")
    print(f"  holding: {r['held_unknown_share']:.1%} of edges unknown, {r['held_true_collision_share']:.1%} truly "
          f"collide (x{r['held_unknown_share'] / max(r['held_true_collision_share'], 1e-12):.2f}); held part vs shelf "
          f"and arm settled at build: {r['held_static']}")
    print(f"  faster than every DRM: {r['spite_faster_than_every_drm']}; fewer false unknowns than every DRM: "
          f"{r['spite_sharper_than_every_drm']}")
    _print_table(r, "tradeoff", "trade-off (SPITE volume samples per resolution step)", lambda t: (
        f"{t['substeps']} substeps: false unknowns {t['false_unknown_rate']:6.1%}, update "
        f"{t['update_ms_median']:.3f} ms median ({t['update_ms_p95']:.3f} p95), "
        f"{t['volumes_bytes'] / 1e6:7.1f} MB ({t['bytes_per_edge']:,.0f} B/edge), {t['boxes']:,} boxes"))
    _print_table(r, "scaling", "scaling (same scene, plain PRMs)", lambda s: (
        f"{s['edges']:7d} edges, {s['boxes']:>11,} boxes, {s['cache_file_bytes'] / 1e6:6.1f} MB on disk: "
        f"build {s['build_s']:6.1f} s, update {s['update_ms_median']:.3f} ms median ({s['update_ms_p95']:.3f} p95), "
        f"{s['blocked_per_update']:.0f} elements blocked per move"))
    if "scaling" in r:
        print(f"    {r['scaling_edge_growth']:.1f}x the edges -> {r['scaling_update_growth']:.2f}x the update time")
    if "targets" in r:
        print("  targets: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in r["targets"].items()))
