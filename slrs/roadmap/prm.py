"""PRM roadmap of the arm (Kavraki et al. 1996), built against the shelf only.

Movable objects are ignored here; SPITE tracks them later. Nodes keep the scene's
safety margin from the shelf and the static obstacles, and an edge is kept only if
its whole straight-line motion does (slrs.validity.continuous), not only its
samples at the joint resolution. Every grasp and
pre-grasp configuration is a node, and the build keeps sampling until all
grasps sit in one connected component. The roadmap is plain arrays (node
configurations, edge index pairs) for vectorised work, with a networkx view
for graph algorithms.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.spatial import cKDTree

from slrs.core.progress import ProgressFn, no_progress
from slrs.grasping.grasps import GraspSet, home_config, sampling_bounds
from slrs.model.robot import Robot
from slrs.model.scene import Scene
from slrs.roadmap.graph import Roadmap, RoadmapError
from slrs.validity.collision import CollisionChecker
from slrs.validity.continuous import MotionChecker

SAMPLE, GRASP, PREGRASP, HOME = 0, 1, 2, 3


def _connect(nodes: np.ndarray, new: np.ndarray, k: int, existing: set[tuple[int, int]]) -> np.ndarray:
    """Candidate edges from each node in `new` to its k nearest neighbours, not yet tried."""
    tree = cKDTree(nodes)
    kk = min(k + 1, len(nodes))
    _, nbr = tree.query(nodes[new], k=kk)
    nbr = np.atleast_2d(nbr)
    a = np.repeat(new, nbr.shape[1])
    b = nbr.ravel()
    pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], 1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    pairs = np.unique(pairs, axis=0)
    if existing:
        keep = np.array([(int(x), int(y)) not in existing for x, y in pairs], dtype=bool)
        pairs = pairs[keep]
    return pairs


def build_roadmap(scene: Scene, robot: Robot, checker: CollisionChecker, grasps: GraspSet,
                  progress: ProgressFn = no_progress, motion: MotionChecker | None = None) -> Roadmap:
    """Sample, connect k-nearest neighbours with shelf-free straight edges, repeat until grasps connect.

    `motion` decides nodes and edges (default: one keeping the scene's safety margin).
    """
    t0 = time.perf_counter()
    spec = scene.planner
    if motion is None:
        motion = MotionChecker(checker, spec.safety_margin, scene.support_names(), spec.resolution)
    rng = np.random.default_rng(spec.seed + 1)
    lo, hi = sampling_bounds(scene, robot)
    home = home_config(scene, robot)
    if not motion.configs_clear(home[None])[0]:
        raise RoadmapError(f"scene {scene.name!r}: the home configuration {np.round(home, 3).tolist()} is in collision "
                           f"or closer than planner.safety_margin ({spec.safety_margin} m) to a static obstacle")
    G = len(grasps)
    nodes = np.vstack([grasps.q, grasps.pre_q, home[None]])
    kind = np.concatenate([np.full(G, GRASP), np.full(G, PREGRASP), [HOME]])
    grasp_node, pre_node, home_node = np.arange(G), np.arange(G, 2 * G), 2 * G
    # The approach edges were already checked when the grasps were made.
    edges = [np.stack([grasp_node, pre_node], 1)]
    tried: set[tuple[int, int]] = {(int(a), int(b)) for a, b in edges[0]}
    missing: list[int] = []  # set by every round (planner.max_rounds >= 1)
    for rnd in range(spec.max_rounds):
        want = spec.samples if rnd == 0 else spec.samples // 2
        new = _sample_free(motion, lo, hi, want, rng, nodes, grasp_node if rnd > 0 else None)
        start = len(nodes)
        nodes = np.vstack([nodes, new])
        kind = np.concatenate([kind, np.full(len(new), SAMPLE)])
        fresh = np.arange(start, len(nodes)) if rnd > 0 else np.arange(len(nodes))
        cand = _connect(nodes, fresh, spec.k, tried)
        tried.update((int(a), int(b)) for a, b in cand)
        ok = _check_edges(motion, nodes, cand, spec.resolution, progress, f"edges (round {rnd + 1})")
        edges.append(cand[ok])
        E = np.vstack(edges)
        missing = unconnected(len(nodes), E, np.concatenate([grasp_node, pre_node, [home_node]]))
        if not missing:
            break
    else:
        names = [scene.placements[grasps.placement[i % G]].name for i in missing if i < 2 * G]
        raise RoadmapError(
            f"scene {scene.name!r}: after {spec.max_rounds} rounds, {len(missing)} grasp nodes are not connected "
            f"to the main component (placements: {sorted(set(names))}); raise planner.samples or planner.max_rounds"
        )
    E = np.vstack(edges)
    return Roadmap(nodes, E, kind, grasp_node, pre_node, home_node, spec.resolution,
                   build_s=time.perf_counter() - t0)


def _sample_free(motion: MotionChecker, lo: np.ndarray, hi: np.ndarray, n: int, rng: np.random.Generator,
                 nodes: np.ndarray, focus: np.ndarray | None) -> np.ndarray:
    """n samples clear of the statics by the margin: uniform, plus (in later rounds) Gaussian around the grasps."""
    out = []
    got = 0
    while got < n:
        batch = rng.uniform(lo, hi, (max(n, 256), len(lo)))
        if focus is not None:
            half = len(batch) // 2
            centres = nodes[rng.choice(focus, half)]
            batch[:half] = np.clip(centres + rng.normal(0, 0.35, (half, len(lo))), lo, hi)
        free = batch[motion.configs_clear(batch)]
        out.append(free)
        got += len(free)
    return np.vstack(out)[:n]


def _check_edges(motion: MotionChecker, nodes: np.ndarray, pairs: np.ndarray, resolution: float,
                 progress: ProgressFn, stage: str, chunk: int = 400) -> np.ndarray:
    """Which candidate edges keep the margin from the statics, and do not touch the arm itself, along their
    whole motion (so the runtime never checks the empty arm against the statics again)."""
    ok = np.zeros(len(pairs), dtype=bool)
    for s in range(0, len(pairs), chunk):
        sl = slice(s, s + chunk)
        ok[sl] = motion.segments_free(nodes[pairs[sl, 0]], nodes[pairs[sl, 1]])
        progress(stage, min(s + chunk, len(pairs)), len(pairs))
    if len(pairs) == 0:
        progress(stage, 1, 1)
    return ok


def unconnected(n: int, edges: np.ndarray, required: np.ndarray) -> list[int]:
    """Required nodes outside the component that holds most of them."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    A = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, labels = connected_components(A, directed=False)
    main = np.bincount(labels[required]).argmax()
    return [int(i) for i in required if labels[i] != main]
