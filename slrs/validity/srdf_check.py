"""Verify an SRDF's "never in collision" pairs on a roadmap, in continuous time.

MoveIt's setup assistant writes `<disable_collisions>` for link pairs it never saw touch among random
samples, so a pair can be disabled and still meet: the bundled UR5's SRDF disables its forearm against
wrists 2 and 3, which a folded wrist drives into each other. Every disabled pair (not on the same or
adjacent frames, not touching at home) is checked on every node and along every edge of a roadmap with
the continuous-time checker (slrs.validity.continuous: a proof of non-contact along the whole edge, not
samples), and the pairs found in contact are reported, for the build to check from then on.

Finding a pair on the roadmap means building the grasps and the roadmap again with it checked. So before the
build, `srdf_pairs_in_contact_sampled` tries the pairs along random short motions in the roadmap's joint box (a
sample: what it finds touches; what it misses, the roadmap check still finds), and the build checks those from
the start. A pair that never touches on the roadmap changes nothing the build decides, so the grasps and the
roadmap come out the same either way, built once instead of twice.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace

import numpy as np

from slrs.validity.continuous import MotionChecker

SAMPLED_MOTIONS = 2000  # random motions tried before the build
SAMPLED_STEP = 0.5  # rad: each one's length, about a roadmap edge's


@dataclass(frozen=True)
class PairContact:
    """An SRDF-disabled body pair (indices into the robot's bodies) in contact on a roadmap."""

    pair: tuple[int, int]
    links: tuple[str, str]
    edges: int  # roadmap edges along which the pair touches
    nodes: int  # roadmap nodes at which it touches
    sampled: bool = False  # found on the joint-box sample before the build: edges and nodes count its motions


def srdf_pairs_in_contact(motion: MotionChecker, nodes: np.ndarray, edges: np.ndarray) -> list[PairContact]:
    """The checker's SRDF-disabled pairs (`CollisionChecker.srdf_pairs`) that touch at a node (N, dof) or along
    an edge (E, 2) of a roadmap; the arm alone (no obstacles, no margin: contact only)."""
    checker = motion.checker
    cand = np.asarray(checker.srdf_pairs, dtype=int).reshape(-1, 2)
    if not len(cand) or not len(nodes):
        return []
    view = copy.copy(checker)  # the same bodies, checking only the disabled pairs
    view.self_pairs = cand
    mc = MotionChecker(view, 0.0, (), motion.resolution)
    edges = np.asarray(edges, dtype=int).reshape(-1, 2)
    Qa, Qb = nodes[edges[:, 0]], nodes[edges[:, 1]]
    bad_e = ~mc.segments_free(Qa, Qb, None, check_static=False) if len(edges) else np.zeros(0, bool)
    bad_n = ~mc.configs_clear(nodes, None, check_static=False)
    if not (bad_e.any() or bad_n.any()):
        return []
    out = []
    names = checker.body_names
    for i, j in cand.tolist():  # which pairs: each alone, on the edges and nodes found touching
        view.self_pairs = np.array([[i, j]], dtype=int)
        e = int((~mc.segments_free(Qa[bad_e], Qb[bad_e], None, check_static=False)).sum()) if bad_e.any() else 0
        n = int((~mc.configs_clear(nodes[bad_n], None, check_static=False)).sum()) if bad_n.any() else 0
        if e or n:
            out.append(PairContact((i, j), (names[i], names[j]), e, n))
    return out


def srdf_pairs_in_contact_sampled(motion: MotionChecker, lo: np.ndarray, hi: np.ndarray, seed: int = 0,
                                  motions: int = SAMPLED_MOTIONS, step: float = SAMPLED_STEP) -> list[PairContact]:
    """The checker's SRDF-disabled pairs that touch along `motions` random straight motions of length `step` in
    the joint box [lo, hi] (the roadmap's), or at their ends; seeded, so the same robot and box give the same
    pairs. Each motion checked in continuous time, as on the roadmap."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    rng = np.random.default_rng(seed)
    Qa = rng.uniform(lo, hi, (motions, len(lo)))
    d = rng.normal(size=Qa.shape)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    Qb = np.clip(Qa + step * d, lo, hi)
    edges = np.stack([np.arange(motions), np.arange(motions) + motions], axis=1)
    found = srdf_pairs_in_contact(motion, np.vstack([Qa, Qb]), edges)
    return [replace(c, sampled=True) for c in found]
