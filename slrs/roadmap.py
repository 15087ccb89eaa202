"""PRM roadmap of the arm (Kavraki et al. 1996), built against the shelf only.

Movable objects are ignored here; SPITE tracks them later. Every grasp and
pre-grasp configuration is a node, and the build keeps sampling until all
grasps sit in one connected component. The roadmap is plain arrays (node
configurations, edge index pairs) for vectorised work, with a networkx view
for graph algorithms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from slrs.collision import CollisionChecker
from slrs.errors import SlrsError
from slrs.grasps import GraspSet, home_config, sampling_bounds
from slrs.progress import ProgressFn, no_progress
from slrs.robot import Robot
from slrs.scene import Scene

SAMPLE, GRASP, PREGRASP, HOME = 0, 1, 2, 3


class RoadmapError(SlrsError):
    """The roadmap could not connect every grasp."""


@dataclass
class Roadmap:
    """Nodes (N, dof), undirected edges (E, 2) with i < j, and what each node is."""

    nodes: np.ndarray
    edges: np.ndarray
    kind: np.ndarray  # (N,) SAMPLE / GRASP / PREGRASP / HOME
    grasp_node: np.ndarray  # (G,) node of each grasp configuration
    pregrasp_node: np.ndarray  # (G,) node of each pre-grasp configuration
    home_node: int
    resolution: float
    build_s: float = 0.0
    stats: dict = field(default_factory=dict)

    @property
    def lengths(self) -> np.ndarray:
        """Euclidean joint-space length of every edge."""
        return np.linalg.norm(self.nodes[self.edges[:, 1]] - self.nodes[self.edges[:, 0]], axis=1)

    @cached_property
    def graph(self) -> nx.Graph:
        """networkx view: node ids are row indices; edges carry `index` and `length`."""
        g = nx.Graph()
        g.add_nodes_from(range(len(self.nodes)))
        L = self.lengths
        g.add_edges_from((int(a), int(b), {"index": i, "length": float(L[i])}) for i, (a, b) in enumerate(self.edges))
        return g

    @cached_property
    def edge_index(self) -> dict[tuple[int, int], int]:
        """(min, max) node pair -> edge row."""
        return {(int(a), int(b)): i for i, (a, b) in enumerate(self.edges)}

    def edge_of(self, a: int, b: int) -> int:
        return self.edge_index[(min(a, b), max(a, b))]

    @cached_property
    def _csr(self) -> tuple[csr_matrix, np.ndarray]:
        """Symmetric adjacency built once, and the edge row behind each stored entry."""
        E, N = len(self.edges), len(self.nodes)
        rows = np.concatenate([self.edges[:, 0], self.edges[:, 1]])
        cols = np.concatenate([self.edges[:, 1], self.edges[:, 0]])
        ids = np.concatenate([np.arange(E), np.arange(E)])
        g = csr_matrix((ids + 1.0, (rows, cols)), shape=(N, N))
        return g, (g.data - 1.0).astype(np.int64)

    def shortest_path(self, a: int, b: int, weights: np.ndarray) -> list[int] | None:
        """Cheapest node path a -> b under per-edge `weights` (E,); inf removes an edge.

        Every search reuses one sparse structure with fresh weights (no shared
        state is written, so concurrent searches are safe). None if b is unreachable.
        """
        if a == b:
            return [a]
        g, entry_edge = self._csr
        # csgraph ignores stored zeros, so keep every finite cost strictly positive.
        w = np.maximum(np.asarray(weights, dtype=float), 1e-12)[entry_edge]
        graph = csr_matrix((w, g.indices, g.indptr), shape=g.shape)
        dist, pred = dijkstra(graph, indices=a, return_predecessors=True)
        if not np.isfinite(dist[b]):
            return None
        path = [b]
        while path[-1] != a:
            path.append(int(pred[path[-1]]))
        return path[::-1]

    def arrays(self) -> dict[str, np.ndarray]:
        return {"rm_nodes": self.nodes, "rm_edges": self.edges, "rm_kind": self.kind,
                "rm_grasp_node": self.grasp_node, "rm_pregrasp_node": self.pregrasp_node,
                "rm_home_node": np.array(self.home_node), "rm_resolution": np.array(self.resolution),
                "rm_build_s": np.array(self.build_s)}

    @classmethod
    def from_arrays(cls, d: dict[str, np.ndarray]) -> "Roadmap":
        return cls(d["rm_nodes"], d["rm_edges"], d["rm_kind"], d["rm_grasp_node"], d["rm_pregrasp_node"],
                   int(d["rm_home_node"]), float(d["rm_resolution"]), float(d["rm_build_s"]))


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
                  progress: ProgressFn = no_progress) -> Roadmap:
    """Sample, connect k-nearest neighbours with shelf-free straight edges, repeat until grasps connect."""
    import time

    t0 = time.perf_counter()
    spec = scene.planner
    rng = np.random.default_rng(spec.seed + 1)
    lo, hi = sampling_bounds(scene, robot)
    home = home_config(scene, robot)
    if not checker.configs_free(home[None])[0]:
        raise RoadmapError(f"scene {scene.name!r}: the home configuration {np.round(home, 3).tolist()} is in collision")
    G = len(grasps)
    nodes = np.vstack([grasps.q, grasps.pre_q, home[None]])
    kind = np.concatenate([np.full(G, GRASP), np.full(G, PREGRASP), [HOME]])
    grasp_node, pre_node, home_node = np.arange(G), np.arange(G, 2 * G), 2 * G
    # The approach edges were already checked when the grasps were made.
    edges = [np.stack([grasp_node, pre_node], 1)]
    tried: set[tuple[int, int]] = {(int(a), int(b)) for a, b in edges[0]}
    checked = attempted = 0
    for rnd in range(spec.max_rounds):
        want = spec.samples if rnd == 0 else spec.samples // 2
        new = _sample_free(checker, lo, hi, want, rng, nodes, grasp_node if rnd > 0 else None)
        start = len(nodes)
        nodes = np.vstack([nodes, new])
        kind = np.concatenate([kind, np.full(len(new), SAMPLE)])
        fresh = np.arange(start, len(nodes)) if rnd > 0 else np.arange(len(nodes))
        cand = _connect(nodes, fresh, spec.k, tried)
        tried.update((int(a), int(b)) for a, b in cand)
        ok = _check_edges(checker, nodes, cand, spec.resolution, progress, f"edges (round {rnd + 1})")
        edges.append(cand[ok])
        checked += int(ok.sum())
        attempted += len(cand)
        E = np.vstack(edges)
        missing = _unconnected(len(nodes), E, np.concatenate([grasp_node, pre_node, [home_node]]))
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
                   build_s=time.perf_counter() - t0,
                   stats={"rounds": rnd + 1, "candidate_edges": attempted, "free_edges": checked})


def _sample_free(checker: CollisionChecker, lo: np.ndarray, hi: np.ndarray, n: int, rng: np.random.Generator,
                 nodes: np.ndarray, focus: np.ndarray | None) -> np.ndarray:
    """n collision-free samples: uniform, plus (in later rounds) Gaussian around the grasps."""
    out = []
    got = 0
    while got < n:
        batch = rng.uniform(lo, hi, (max(n, 256), len(lo)))
        if focus is not None:
            half = len(batch) // 2
            centres = nodes[rng.choice(focus, half)]
            batch[:half] = np.clip(centres + rng.normal(0, 0.35, (half, len(lo))), lo, hi)
        free = batch[checker.configs_free(batch)]
        out.append(free)
        got += len(free)
    return np.vstack(out)[:n]


def _check_edges(checker: CollisionChecker, nodes: np.ndarray, pairs: np.ndarray, resolution: float,
                 progress: ProgressFn, stage: str, chunk: int = 400) -> np.ndarray:
    ok = np.zeros(len(pairs), dtype=bool)
    for s in range(0, len(pairs), chunk):
        sl = slice(s, s + chunk)
        ok[sl] = checker.edges_free(nodes[pairs[sl, 0]], nodes[pairs[sl, 1]], resolution)
        progress(stage, min(s + chunk, len(pairs)), len(pairs))
    if len(pairs) == 0:
        progress(stage, 1, 1)
    return ok


def _unconnected(n: int, edges: np.ndarray, required: np.ndarray) -> list[int]:
    """Required nodes outside the component that holds most of them."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    A = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, labels = connected_components(A, directed=False)
    main = np.bincount(labels[required]).argmax()
    return [int(i) for i in required if labels[i] != main]
