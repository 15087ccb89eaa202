"""The roadmap as plain arrays: nodes, edges, lengths, and shortest paths over per-edge weights.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import networkx as nx
import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from slrs.core.errors import SlrsError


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
    def from_arrays(cls, d: dict[str, np.ndarray]) -> Roadmap:
        return cls(d["rm_nodes"], d["rm_edges"], d["rm_kind"], d["rm_grasp_node"], d["rm_pregrasp_node"],
                   int(d["rm_home_node"]), float(d["rm_resolution"]), float(d["rm_build_s"]))


