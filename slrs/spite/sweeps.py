"""What SPITE knows about one roadmap edge, for showing it: the inflated boxes its swept volume is made of (per
arm part, and the held object's part), and the objects that make it UNKNOWN (those whose box meets one of them).

SPITE labels an edge UNKNOWN when some object's bounding box meets one of the edge's outer-approximation
boxes (slrs.spite.labels); this module names which object, and which boxes, so a user can see why.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slrs.core.errors import SlrsError
from slrs.geometry.obb import obbs_meet_box
from slrs.spite.labels import Spite
from slrs.spite.volumes import _uncovered

HELD_PART = "held object"


@dataclass(frozen=True)
class EdgeSweep:
    """The boxes of one edge's swept volume and what blocks them. Box i belongs to part `part[i]`
    (`part_names[part[i]]`; the last part is the held object's, counted only when carrying)."""

    edge: int
    centres: np.ndarray  # (n, 3)
    rotations: np.ndarray  # (n, 3, 3) columns are the box axes in the world
    halves: np.ndarray  # (n, 3) half extents (inflated)
    part: np.ndarray  # (n,) part index
    part_names: tuple[str, ...]
    blockers: tuple[str, ...]  # objects whose box meets an arm box of the edge
    held_blockers: tuple[str, ...]  # objects whose box meets a held-object box of the edge
    hit: np.ndarray  # (n,) bool: the box meets some blocker's box grown by the margin (of the kind that counts)

    @property
    def held(self) -> np.ndarray:
        """(n,) bool: the box is the held object's part."""
        return self.part == len(self.part_names) - 1

    def describe(self, carrying: bool = False) -> str:
        """One sentence: why the edge is UNKNOWN (or that no object meets it)."""
        who = list(self.blockers) + ([n for n in self.held_blockers if n not in self.blockers] if carrying else [])
        if not who:
            return f"edge {self.edge}: no object meets its swept volume"
        parts = sorted({self.part_names[p] for p in self.part[self.hit]})
        verb = "meets" if len(who) == 1 else "meet"
        return (f"edge {self.edge} is UNKNOWN because {', '.join(who)} {verb} its swept volume "
                f"(boxes of {', '.join(parts)})")


def part_names(spite: Spite) -> tuple[str, ...]:
    """The names of the parts SPITE sweeps, in its order: the arm's collision links, then the held object."""
    robot = spite.ws.robot
    bodies = _uncovered(robot.bodies, spite.ws.checker.held_excluded)
    return tuple(robot.bodies[k].link for k in bodies) + (HELD_PART,)


def edge_sweep(spite: Spite, edge: int, carrying: bool = False) -> EdgeSweep:
    """The swept boxes of roadmap edge `edge` and the objects that block it (with the held part's when
    `carrying`: the held part's boxes are always returned, its blockers only count when carrying)."""
    vol = spite.vol
    E = spite.E
    if not 0 <= int(edge) < E:
        raise SlrsError(f"edge {edge!r} is not a roadmap edge (0..{E - 1})")
    chunks = np.flatnonzero(vol.chunk_elem == int(edge))
    samples = np.concatenate([np.arange(vol.chunk_start[k], vol.chunk_stop[k]) for k in chunks])
    parts = np.repeat(np.arange(vol.parts), len(samples))
    rows = parts * vol.samples + np.tile(samples, vol.parts)
    boxes = vol.boxes(rows)
    arm_of, held_of = [], []
    hit = np.zeros(len(rows), bool)
    is_held = parts == vol.parts - 1
    for name in spite.placed:
        arm, held = spite.blocked(name)
        meets = obbs_meet_box(boxes, spite.query_box(name))  # grown by the margin, as SPITE labels
        if edge in arm:
            arm_of.append(name)
            hit |= meets & ~is_held
        if edge in held:
            held_of.append(name)
            if carrying:
                hit |= meets & is_held
    return EdgeSweep(int(edge), boxes[:, :3], boxes[:, 3:12].reshape(-1, 3, 3), boxes[:, 12:15], parts,
                     part_names(spite), tuple(arm_of), tuple(held_of), hit)


def blocked_edges(spite: Spite, name: str, carrying: bool = False) -> np.ndarray:
    """Edge rows object `name` makes UNKNOWN (its arm boxes; with `carrying`, its held-part boxes too)."""
    arm, held = spite.blocked(name)
    rows = np.union1d(arm, held) if carrying else arm
    return rows[rows < spite.E].astype(np.int64)
