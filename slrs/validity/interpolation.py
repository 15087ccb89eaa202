"""Straight-line motions in joint space, sampled at a maximum joint step (the scene's resolution).
"""

from __future__ import annotations

import numpy as np


def interpolate(qa: np.ndarray, qb: np.ndarray, resolution: float) -> np.ndarray:
    """Configurations from qa to qb (both included), no joint moving more than `resolution` per step."""
    steps = max(1, int(np.ceil(np.max(np.abs(qb - qa)) / resolution - 1e-9)))
    t = np.linspace(0.0, 1.0, steps + 1)[:, None]
    return qa + t * (qb - qa)


def edge_steps(Qa: np.ndarray, Qb: np.ndarray, resolution: float) -> np.ndarray:
    """Number of interpolation steps of each edge (E,) at `resolution`."""
    return np.maximum(1, np.ceil(np.max(np.abs(Qb - Qa), axis=1) / resolution - 1e-9).astype(int))


def interpolate_many(Qa: np.ndarray, Qb: np.ndarray, resolution: float,
                     max_steps: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Intermediates of many edges, concatenated: configs (M, dof) and owning edge index (M,).

    `max_steps` caps the steps per edge (evenly spaced, coarser than `resolution`), for drawing.
    """
    steps = edge_steps(Qa, Qb, resolution)
    if max_steps is not None:
        steps = np.minimum(steps, max_steps)
    owner = np.repeat(np.arange(len(steps)), steps + 1)
    starts = np.concatenate([[0], np.cumsum(steps + 1)[:-1]])
    t = (np.arange(len(owner)) - starts[owner]) / steps[owner]
    Q = Qa[owner] + t[:, None] * (Qb[owner] - Qa[owner])
    return Q, owner


