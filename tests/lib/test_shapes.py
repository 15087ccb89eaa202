"""Shapes against fcl: every registered shape type's bounds contain what fcl collides with, its bounding box
contains its drawing mesh, its footprint contains its projection; side grasps and symmetry per type."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from slrs.geometry.shapes import (
    SHAPE_TYPES,
    Box,
    Cylinder,
    Mesh,
    Placed,
    ShapeError,
    Sphere,
    shape_from_dict,
)
from slrs.geometry.transforms import transform

# Every registered type needs examples here (a new shape type adds its own).
EXAMPLES = {
    "cylinder": [Cylinder(0.02, 0.12), Cylinder(0.3, 0.05)],
    "box": [Box((0.04, 0.06, 0.1)), Box((0.2, 0.05, 0.3), np.deg2rad(25.0))],
    "sphere": [Sphere(0.07)],
    "mesh": [Mesh(np.array([[0, 0, 0], [0.2, 0, 0], [0, 0.1, 0], [0.05, 0.05, 0.15]], float) + 0.3,
                  np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3], [0, 2, 3]]))],
}
RNG = np.random.default_rng(7)
POSES = [np.eye(4), transform([0.4, -0.2, 0.3], [0.0, 0.0, 0.7])] + [
    transform(RNG.uniform(-1, 1, 3), RNG.uniform(-np.pi, np.pi, 3)) for _ in range(4)]
SHAPES = [s for kind in sorted(SHAPE_TYPES) for s in EXAMPLES[kind]]


def test_every_registered_type_has_examples() -> None:
    assert set(EXAMPLES) == set(SHAPE_TYPES)


def _fcl(shape, pose) -> fcl.CollisionObject:
    G = shape.geometry_pose(pose)
    o = fcl.CollisionObject(shape.fcl_geometry())
    o.setTransform(fcl.Transform(G[:3, :3], G[:3, 3]))
    return o


def _slab(centre: np.ndarray, R: np.ndarray, axis: int, side: int, at: float) -> fcl.CollisionObject:
    """A 10 m slab in frame (centre, R) covering everything beyond `at` along axis*side."""
    size = np.full(3, 10.0)
    size[axis] = 1.0
    c = np.zeros(3)
    c[axis] = side * (at + 0.5)
    o = fcl.CollisionObject(fcl.Box(*size))
    o.setTransform(fcl.Transform(R, centre + R @ c))
    return o


def _hits(a, b) -> bool:
    return fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.describe())
def test_aabb_and_obb_contain_the_fcl_geometry(shape) -> None:
    for pose in POSES:
        geom = _fcl(shape, pose)
        lo, hi = shape.aabb(pose)
        c, R, h = shape.obb(pose)
        for axis in range(3):
            # Nothing of the fcl geometry lies beyond the AABB's faces or the OBB's faces.
            assert not _hits(geom, _slab(np.zeros(3), np.eye(3), axis, -1, -lo[axis] + 1e-6))
            assert not _hits(geom, _slab(np.zeros(3), np.eye(3), axis, +1, hi[axis] + 1e-6))
            for side in (-1, 1):
                assert not _hits(geom, _slab(c, R, axis, side, h[axis] + 1e-6))
        assert np.allclose(shape.aabbs(pose[None])[0], [lo, hi])


@pytest.mark.parametrize("shape", [s for s in SHAPES if not isinstance(s, Mesh)], ids=lambda s: s.describe())
def test_bounds_are_tight_for_primitives_in_their_own_frame(shape) -> None:
    """Upright and unrotated, the AABB of a cylinder, box or sphere is its exact extent: fcl touches every face."""
    geom = _fcl(shape, np.eye(4))
    c, R, h = shape.obb(np.eye(4))
    for axis in range(3):
        for side in (-1, 1):
            assert _hits(geom, _slab(c, R, axis, side, h[axis] - 1e-4))


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.describe())
def test_mesh_and_footprint_contain_the_shape(shape) -> None:
    for pose in POSES:
        V = (pose[:3, :3] @ shape.mesh().vertices.T).T + pose[:3, 3]
        c, R, h = shape.obb(pose)
        assert np.all(np.abs((V - c) @ R) <= h + 1e-9)  # the drawing mesh lies in the bounding box
        hull = ConvexHull(shape.footprint(pose))  # and its projection in the footprint
        assert np.all(V[:, :2] @ hull.equations[:, :2].T + hull.equations[:, 2] <= 1e-9)


def test_resting_pose_puts_the_bottom_on_the_support() -> None:
    support = transform([0.5, 0.1, 0.25], [0.0, 0.0, 0.4])
    for shape in (Cylinder(0.02, 0.12), Box((0.04, 0.05, 0.1), 0.3), Sphere(0.05)):
        lo, hi = shape.aabb(shape.rest_pose(support))
        assert lo[2] == pytest.approx(0.25) and hi[2] == pytest.approx(0.25 + shape.height)


def test_side_grasps_cylinder_every_yaw_box_its_faces() -> None:
    yaws = np.deg2rad([-30.0, -15.0, 0.0, 15.0, 30.0])
    support = transform([0.5, 0.0, 0.25])
    cyl = Cylinder(0.02, 0.12).side_grasps(support, yaws, 0.05)
    assert [y for _, y in cyl] == pytest.approx(list(yaws))
    assert np.allclose(cyl[0][0], [0.5, 0.0, 0.30])
    assert [y for _, y in Box((0.04, 0.04, 0.1)).side_grasps(support, yaws, 0.05)] == pytest.approx([0.0])
    turned = Box((0.04, 0.04, 0.1), np.deg2rad(80.0)).side_grasps(support, yaws, 0.05)
    assert [y for _, y in turned] == pytest.approx([np.deg2rad(-10.0)])  # 80 - 90 degrees
    assert Box((0.04, 0.04, 0.1), np.deg2rad(45.0)).side_grasps(support, yaws, 0.05) == []


def test_held_yaw_reduces_by_symmetry() -> None:
    assert Cylinder(0.02, 0.1).held_yaw(1.0, -0.3) == 0.0
    square, oblong = Box((0.04, 0.04, 0.1)), Box((0.04, 0.05, 0.1))
    assert square.held_yaw(np.pi / 2, 0.0) == 0.0
    assert oblong.held_yaw(np.pi / 2, 0.0) == pytest.approx(np.pi / 2)
    assert oblong.held_yaw(np.pi, 0.0) == 0.0


def test_shapes_round_trip_through_dicts_and_bad_parameters_are_named() -> None:
    for shape in SHAPES:
        again = shape_from_dict(shape.to_dict(), "x")
        assert again.to_dict() == shape.to_dict()
    with pytest.raises(ShapeError, match=r"f\.toml: field shapes\.a\.type: unknown shape type 'cone'"):
        shape_from_dict({"type": "cone"}, "f.toml", "shapes.a")
    with pytest.raises(ShapeError, match=r"field shapes\.a\.radius: .*greater than 0 \(value -1\)"):
        shape_from_dict({"type": "cylinder", "radius": -1, "height": 1}, "f.toml", "shapes.a")
    with pytest.raises(ShapeError, match=r"a sphere can only be a static obstacle"):
        shape_from_dict({"type": "sphere", "radius": 0.1}, "f.toml", "shapes.a", movable=True)
    with pytest.raises(ShapeError, match=r"triangle refers to vertex 7"):
        shape_from_dict({"type": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "faces": [[0, 1, 7]]}, "f")


def test_mesh_files_load_through_trimesh_with_size_limits(tmp_path) -> None:
    import trimesh

    trimesh.creation.box(extents=[0.1, 0.2, 0.3]).export(tmp_path / "b.stl")
    m = shape_from_dict({"type": "mesh", "file": "b.stl", "scale": 2.0}, "s.toml", "obstacles.0", tmp_path)
    assert np.allclose(m.local_box()[2], [0.1, 0.2, 0.3])
    Placed(m, np.eye(4)).aabb()
    with pytest.raises(ShapeError, match=r"s\.toml: field obstacles\.0: mesh file not found"):
        shape_from_dict({"type": "mesh", "file": "none.stl"}, "s.toml", "obstacles.0", tmp_path)
    with pytest.raises(ShapeError, match=r"30\.0 m across"):
        shape_from_dict({"type": "mesh", "file": "b.stl", "scale": 100.0}, "s.toml", "obstacles.0", tmp_path)


def test_overlap_depth_is_fcls_penetration_and_zero_for_touching() -> None:
    from slrs.geometry.shapes import as_pose, overlap_depth

    tall, short = Cylinder(0.02, 0.12), Cylinder(0.015, 0.09)
    a = Placed(tall, as_pose([0.0, 0.0, 0.06]))
    for d, want in ((0.030, 0.005), (0.035, 0.0), (0.05, 0.0)):
        assert overlap_depth(a, Placed(short, as_pose([d, 0.0, 0.045]))) == pytest.approx(want, abs=1e-6)
    board = Placed(Box((0.4, 0.4, 0.02)), as_pose([0.0, 0.0, -0.01]))
    assert overlap_depth(a, board) == 0.0  # standing on it
    assert overlap_depth(Placed(tall, as_pose([0.0, 0.0, 0.059])), board) == pytest.approx(0.001, abs=1e-6)
