"""What a viewer of slrs needs beyond the planning API: geometry for drawing and editing, one edge's
swept boxes, and the tree-node statuses as constants.

The workbench (`slrs_app`) imports these from here and everything else from the package root. They
are re-exported from the modules that own them, so this module adds no behaviour of its own.
"""

from __future__ import annotations

from slrs.geometry.obb import aabb_overlap, obb_world
from slrs.geometry.shapes import overlap_depth, yaw_matrix
from slrs.geometry.transforms import matrix_to_wxyz
from slrs.model.robot import resolve_uri, urdf_bytes
from slrs.rearrange.events import NodeStatus
from slrs.spite.sweeps import EdgeSweep, blocked_edges, edge_sweep
from slrs.validity.interpolation import interpolate_many

# The tree-node statuses by name (the workbench colours and shapes nodes by them).
OPEN = NodeStatus.OPEN
EXPANDED = NodeStatus.EXPANDED
REACH_PRUNED = NodeStatus.REACH_PRUNED
MOTION_PRUNED = NodeStatus.MOTION_PRUNED
SPITE_PRUNED = NodeStatus.SPITE_PRUNED
CANDIDATE = NodeStatus.CANDIDATE
VALIDATED = NodeStatus.VALIDATED
PERTURBATION = NodeStatus.PERTURBATION

__all__ = [
    "CANDIDATE",
    "EXPANDED",
    "MOTION_PRUNED",
    "OPEN",
    "PERTURBATION",
    "REACH_PRUNED",
    "SPITE_PRUNED",
    "VALIDATED",
    "EdgeSweep",
    "aabb_overlap",
    "blocked_edges",
    "edge_sweep",
    "interpolate_many",
    "matrix_to_wxyz",
    "obb_world",
    "overlap_depth",
    "resolve_uri",
    "urdf_bytes",
    "yaw_matrix",
]
