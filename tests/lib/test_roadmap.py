"""The PRM roadmap: connected grasps, free edges, and a cache that never trusts a bad file."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from slrs.core import cache
from slrs.model.scene import SCENES_DIR, scene_from_dict
from slrs.roadmap.graph import RoadmapError
from slrs.roadmap.prm import GRASP, PREGRASP
from slrs.workspace import load_workspace, robot_for, workspace_key
from tests.independent import ReferenceArm, fcl_box


def test_every_grasp_is_in_one_connected_component(ws) -> None:
    import networkx as nx

    rm = ws.roadmap
    comp = nx.node_connected_component(rm.graph, rm.home_node)
    assert set(rm.grasp_node.tolist()) <= comp and set(rm.pregrasp_node.tolist()) <= comp
    assert np.all(rm.kind[rm.grasp_node] == GRASP) and np.all(rm.kind[rm.pregrasp_node] == PREGRASP)
    assert ws.summary()["connected"] is True


def test_roadmap_edges_are_free_of_the_shelf_by_an_independent_check(ws) -> None:
    from slrs.validity.interpolation import interpolate

    rm = ws.roadmap
    ref = ReferenceArm(ws.robot.urdf_path, ws.scene.base_pose, ws.robot.joint_names)
    shelf = [fcl_box(b.size, b.pose) for b in ws.scene.shelf_boxes]
    rng = np.random.default_rng(5)
    for e in rng.choice(len(rm.edges), 25, replace=False):
        a, b = rm.edges[e]
        for q in interpolate(rm.nodes[a], rm.nodes[b], rm.resolution):
            assert not ref.hits(q, shelf)


def test_nodes_and_edges_are_consistent(ws) -> None:
    rm = ws.roadmap
    assert np.all(rm.edges[:, 0] < rm.edges[:, 1])
    assert len(np.unique(rm.edges, axis=0)) == len(rm.edges)
    assert rm.edge_of(int(rm.grasp_node[0]), int(rm.pregrasp_node[0])) >= 0
    assert ws.checker.configs_free(rm.nodes).all()


def _small_scene(samples: int = 600, rounds: int = 8, k: int = 8, small_grid: bool = True):
    data = tomllib.loads((SCENES_DIR / "shelf_3x6.toml").read_text())
    data["name"] = "small"
    data["planner"].update(samples=samples, max_rounds=rounds, k=k)
    if small_grid:
        data["grid"].update(rows=2, cols=3, excluded=[])
        data["shelf"].update(width=0.40)
        data["objects"].update(names=["a"], start=["r0c0"], goal=["r1c2"], colors=[[1, 2, 3]])
    return scene_from_dict(data)


@pytest.mark.slow
def test_cache_hit_stale_and_corrupt(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("SLRS_CACHE_DIR", str(tmp_path))
    sc = _small_scene()
    built: list[tuple] = []
    cold = load_workspace(sc, progress=lambda *step: built.append(step))
    assert not cold.cached and built  # building reports its progress
    rebuilt: list[tuple] = []
    warm = load_workspace(sc, progress=lambda *step: rebuilt.append(step))
    assert warm.cached and rebuilt == []  # loaded from the cache: nothing was built again
    np.testing.assert_array_equal(warm.roadmap.edges, cold.roadmap.edges)
    # A corrupted file is detected and rebuilt, never trusted.
    path = cache.path_for("workspace", cold.key)
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    path.write_bytes(bytes(raw))
    assert cache.load("workspace", cold.key) is None
    again = load_workspace(sc)
    assert not again.cached
    np.testing.assert_array_equal(again.roadmap.edges, cold.roadmap.edges)  # deterministic given the seed
    # A file whose key does not match (a stale file under the same name) is not trusted either.
    arrays = cache.load("workspace", cold.key)
    cache.save("workspace", cold.key, arrays)
    data = dict(np.load(path))
    data["__key__"] = np.array("stale")
    np.savez(path, **data)
    assert cache.load("workspace", cold.key) is None
    # Changing the planner settings changes the key (the key alone: no need to build that roadmap).
    other = _small_scene(samples=601)
    assert workspace_key(other, robot_for(other)) != cold.key == workspace_key(sc, robot_for(sc))


@pytest.mark.slow
def test_unconnectable_roadmap_names_the_placements(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("SLRS_CACHE_DIR", str(tmp_path))
    with pytest.raises(RoadmapError, match=r"not connected .*placements: \[.*'r\dc\d'"):
        load_workspace(_small_scene(samples=10, rounds=1, k=2, small_grid=False))


def _cli(*args: str, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slrs.cli", *args], capture_output=True, text=True, env=env)


@pytest.mark.slow
def test_cli_build_json_and_errors(ws) -> None:
    out = _cli("build", "--json")
    assert out.returncode == 0, out.stderr
    rec = json.loads(out.stdout)
    assert {"nodes", "edges", "grasps", "connected", "build_s", "cached"} <= rec.keys()
    assert rec["cached"] is True and rec["connected"] is True and rec["edges"] == len(ws.roadmap.edges)
    bad = _cli("build", "no_such_scene")
    assert bad.returncode == 2
    assert "slrs: error: scene 'no_such_scene' not found" in bad.stderr and "Traceback" not in bad.stderr
