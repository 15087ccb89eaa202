"""Robots as they come: any collision mesh gives conservative convex pieces, and every URDF installed in a
robot-description package either builds a workspace on a generic shelf or fails with one line."""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path

import fcl
import numpy as np
import pytest
import trimesh

from slrs.cli import main
from slrs.geometry.fcl_objects import collision_object
from slrs.geometry.hulls import PAD, points_hull, robust_hull
from slrs.validity.pieces import MAX_PIECES, convex_pieces


def _covered(mesh: trimesh.Trimesh, pieces: list) -> np.ndarray:
    """Per vertex of the mesh: whether some convex piece touches a sphere of 1 micrometre around it."""
    out = np.zeros(len(mesh.vertices), dtype=bool)
    for i, v in enumerate(mesh.vertices):
        probe = collision_object(fcl.Sphere(1e-6), np.block([[np.eye(3), v[:, None]], [np.zeros((1, 3)), 1.0]]))
        out[i] = any(fcl.collide(p.obj, probe, fcl.CollisionRequest(), fcl.CollisionResult()) for p in pieces)
    return out


def _triangles(n: int, seed: int = 0) -> trimesh.Trimesh:
    """n separate single triangles scattered in a 0.2 m box (a visual mesh split per face)."""
    rng = np.random.default_rng(seed)
    v = (rng.uniform(-0.1, 0.1, (n, 1, 3)) + rng.uniform(-0.01, 0.01, (n, 3, 3))).reshape(-1, 3)
    return trimesh.Trimesh(v, np.arange(3 * n).reshape(n, 3), process=False)


DEGENERATE = {
    "one_triangle": trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], [[0, 1, 2]], process=False),
    "needle": trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], [[0, 1, 2]], process=False),
    "flat_plate": trimesh.creation.box(extents=[0.2, 0.1, 0.0]),
    "many_triangles": _triangles(200),
    "box_and_a_stray_triangle": trimesh.util.concatenate([
        trimesh.creation.box(extents=[0.05, 0.05, 0.05]),
        trimesh.Trimesh([[0.3, 0, 0], [0.31, 0, 0], [0.3, 0.01, 0]], [[0, 1, 2]], process=False)]),
}


@pytest.mark.parametrize("case", sorted(DEGENERATE))
def test_degenerate_meshes_get_convex_pieces_containing_every_vertex(case: str) -> None:
    mesh = DEGENERATE[case]
    pieces, exact = convex_pieces(mesh)
    assert 1 <= len(pieces) <= MAX_PIECES
    assert _covered(mesh, pieces).all()
    assert not exact or case == "flat_plate"


def test_a_flat_hull_is_thickened_by_pad_and_no_more() -> None:
    hull = points_hull(np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], dtype=float))
    assert hull.volume > 0
    assert np.ptp(hull.vertices[:, 2]) == pytest.approx(2 * PAD)
    one = points_hull(np.zeros((1, 3)))  # a single point: a small solid around it
    assert one.volume > 0 and np.abs(one.vertices).max() <= 2 * PAD
    box = trimesh.creation.box(extents=[0.1, 0.2, 0.3])
    assert robust_hull(box).volume == pytest.approx(0.1 * 0.2 * 0.3)


def test_a_stray_triangle_becomes_its_own_piece_rather_than_bloating_the_hull() -> None:
    mesh = DEGENERATE["box_and_a_stray_triangle"]
    pieces, _ = convex_pieces(mesh)
    assert len(pieces) == 2  # the box, and the triangle's thin hull: far tighter than one hull of both


# -- every installed robot description --------------------------------------------------------------------


def installed_urdfs() -> list[Path]:
    """Every .urdf file any installed distribution ships (cmeel `share/` folders included)."""
    found = set()
    for dist in importlib.metadata.distributions():
        for f in dist.files or []:
            if str(f).endswith(".urdf"):
                found.add(Path(str(dist.locate_file(f))).resolve())
    return sorted(found)


def tool_link_of(urdf: Path) -> str:
    """The link a researcher would name: the SRDF's end effector parent, else its first chain's tip, else the
    URDF's deepest link."""
    srdf = urdf.with_suffix(".srdf")
    if srdf.is_file():
        root = ET.parse(srdf).getroot()
        for tag, attr in (("end_effector", "parent_link"), ("group/chain", "tip_link")):
            el = root.find(tag)
            if el is not None and el.get(attr):
                return str(el.get(attr))
    root = ET.parse(urdf).getroot()
    parent = {j.find("child").get("link"): j.find("parent").get("link")  # type: ignore[union-attr]
              for j in root.iter("joint") if j.find("child") is not None and j.find("parent") is not None}

    def depth(link: str) -> int:
        d = 0
        while link in parent and d < 1000:
            link, d = parent[link], d + 1
        return d

    links = [el.get("name", "") for el in root.iter("link")]
    return max(links, key=depth) if links else "tool0"


GENERIC = """name = "generic_{name}"

[robot]
urdf = "{urdf}"
tool_link = "{tool}"

[grid]
rows = 1
cols = 2

[objects]
names = ["a"]

[planner]
samples = 40
k = 4
ik_seeds = 8
max_rounds = 1
grasp_yaws_deg = [0.0]
"""


def test_the_installed_robot_descriptions_are_found() -> None:
    names = {p.name for p in installed_urdfs()}
    assert {"ur5_gripper.urdf", "kinova_robotiq.urdf"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("urdf", installed_urdfs(), ids=lambda p: p.stem)
def test_every_installed_urdf_builds_or_fails_in_one_line(urdf: Path, tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("SLRS_CACHE_DIR", str(tmp_path / "cache"))
    scene = tmp_path / "scene.toml"
    scene.write_text(GENERIC.format(name=urdf.stem, urdf=urdf, tool=tool_link_of(urdf)))
    capsys.readouterr()
    rc = main(["build", "--json", str(scene)])  # --json: no progress bars on stderr, only an error
    err = capsys.readouterr().err
    assert "Traceback" not in err, err[:3000]
    if rc != 0:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert rc == 2 and len(lines) == 1, err[:3000]
