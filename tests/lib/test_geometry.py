"""Box geometry against fcl, the independent reference."""

from __future__ import annotations

import fcl
import numpy as np

from slrs.geometry.obb import obbs_meet_box, pack_obbs
from slrs.geometry.transforms import (
    invert,
    matrix_to_wxyz,
    rotation_error,
    rpy_matrix,
    transform,
)


def _random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.stack([rpy_matrix(rng.uniform(-np.pi, np.pi, 3)) for _ in range(n)])


def test_obb_vs_aabb_separating_axes_agree_with_fcl() -> None:
    rng = np.random.default_rng(0)
    n = 3000
    centres = rng.uniform(-0.3, 0.3, (n, 3))
    rots = _random_rotations(rng, n)
    halves = rng.uniform(0.01, 0.2, (n, 3))
    box = np.array([[-0.1, -0.05, -0.15], [0.12, 0.07, 0.05]])
    ours = obbs_meet_box(pack_obbs(centres, rots, halves, np.float64), box)
    ref_box = fcl.CollisionObject(fcl.Box(*(box[1] - box[0])))
    ref_box.setTransform(fcl.Transform(np.eye(3), (box[0] + box[1]) / 2))
    ref = np.empty(n, dtype=bool)
    for i in range(n):
        o = fcl.CollisionObject(fcl.Box(*(2 * halves[i])))
        o.setTransform(fcl.Transform(rots[i], centres[i]))
        ref[i] = fcl.collide(o, ref_box, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
    assert 0.2 < ref.mean() < 0.8  # both answers are well represented
    assert np.array_equal(ours, ref)


def test_transforms_invert_and_rotation_error_is_zero_at_target() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        T = transform(rng.normal(size=3), rng.uniform(-3, 3, 3))
        np.testing.assert_allclose(invert(T) @ T, np.eye(4), atol=1e-12)
        assert np.allclose(rotation_error(T[:3, :3], T[:3, :3]), 0)
        q = matrix_to_wxyz(T[:3, :3])
        w, x, y, z = q
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                      [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                      [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
        np.testing.assert_allclose(R, T[:3, :3], atol=1e-9)


def test_smallest_three_quaternions_decode_to_the_rotation() -> None:
    """Packed quaternions (3 int16) give back rotations within the packing's step, including the axis-aligned
    and 45-degree cases where the dropped component ties or is the last one."""
    from scipy.spatial.transform import Rotation

    from slrs.geometry.obb import _quat_matrix, quat_pack

    R = Rotation.random(2000, random_state=4)
    special = Rotation.from_quat([[0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.5, 0.5, 0.5, 0.5],
                                  [-0.5, 0.5, -0.5, 0.5], [0.5**0.5, 0, 0, 0.5**0.5], [0, -(0.5**0.5), 0.5**0.5, 0]])
    for rot in (R, special):
        q = quat_pack(rot.as_quat())
        assert q.dtype == np.int16 and q.shape == (len(rot), 3)
        assert np.abs(_quat_matrix(q) - rot.as_matrix()).max() < 2e-4
