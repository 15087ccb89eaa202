"""The artefact cache: least-recently-used eviction under a size cap, `slrs cache list|clear`, narrow keys."""

from __future__ import annotations

import dataclasses
import json
import os
import time

import numpy as np
import pytest

from slrs.cli import main
from slrs.core import cache


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("SLRS_CACHE_DIR", str(tmp_path))
    return tmp_path


def _age(path, days: float) -> None:
    t = time.time() - days * 86400
    os.utime(path, (t, t))


def test_the_size_cap_evicts_the_least_recently_used_files(cache_dir, monkeypatch):
    monkeypatch.setenv("SLRS_CACHE_MAX_GB", "0")  # no cap while filling
    paths = {n: cache.save("art", n * 8, {"a": np.zeros(25_000)}) for n in "abcd"}  # ~200 kB each
    for n, days in zip("abcd", (4, 3, 2, 1)):
        _age(paths[n], days)
    assert cache.load("art", "a" * 8) is not None  # a hit makes "a" the most recently used
    size = paths["a"].stat().st_size
    monkeypatch.setenv("SLRS_CACHE_MAX_GB", str(3.5 * size / 1e9))
    cache.save("art", "e" * 8, {"a": np.zeros(25_000)})  # 5 files, room for 3: b and c go
    left = {e.path for e in cache.entries()}
    assert left == {paths["a"], paths["d"], cache.path_for("art", "e" * 8)}
    assert cache.load("art", "b" * 8) is None and cache.load("art", "a" * 8) is not None


def test_cache_list_and_clear_older_than(cache_dir, monkeypatch, capsys):
    monkeypatch.setenv("SLRS_CACHE_MAX_GB", "0")
    old = cache.save("spite", "k1", {"x": np.arange(10)})
    new = cache.save("drm5mm", "k2", {"x": np.arange(10)})
    _age(old, 10)
    assert main(["cache", "list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed["files"] == 2 and {e["name"] for e in listed["entries"]} == {"spite", "drm5mm"}
    assert main(["cache", "clear", "--older-than", "7", "--json"]) == 0
    cleared = json.loads(capsys.readouterr().out)
    assert [e["file"] for e in cleared["entries"]] == [old.name]
    assert not old.exists() and new.exists()
    assert main(["cache", "clear"]) == 0 and not new.exists()
    assert "removed 1 files" in capsys.readouterr().out


def test_bad_cache_settings_are_one_line_errors(cache_dir, monkeypatch, capsys):
    monkeypatch.setenv("SLRS_CACHE_MAX_GB", "lots")
    assert main(["cache", "list"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "SLRS_CACHE_MAX_GB='lots'" in err
    assert main(["cache", "clear", "--older-than", "-3"]) == 2  # a usage error: argparse's status, returned
    assert capsys.readouterr().err.count("\n") == 1


def test_the_volumes_key_follows_what_decides_the_arrays(ws):
    from slrs.spite.volumes import CHUNK, SUBSTEPS, volumes_key

    k = volumes_key(ws, CHUNK, SUBSTEPS)
    # The workspace key covers the planner code and the objects' size; neither changes a swept box.
    assert volumes_key(dataclasses.replace(ws, key="edited collision.py"), CHUNK, SUBSTEPS) == k
    moved = dataclasses.replace(ws.roadmap, nodes=ws.roadmap.nodes + 1e-9)
    assert volumes_key(dataclasses.replace(ws, roadmap=moved), CHUNK, SUBSTEPS) != k
    assert volumes_key(ws, CHUNK, SUBSTEPS + 1) != k


def test_the_build_keys_cover_every_build_module_and_nothing_else(tmp_path):
    """Edited on a copy of the sources: a shape module's edit, or a new shape module, changes the code part of
    the workspace key and of SPITE's volumes key; an edit to the workbench or to the planner (rearrange) changes
    neither, and one to SPITE's own modules only the volumes key."""
    import shutil
    from pathlib import Path

    from slrs.spite import volumes
    from slrs.workspace import build_digest

    repo = Path(cache.SOURCE_ROOT)
    skip = shutil.ignore_patterns("__pycache__", "*.pyc")
    shutil.copytree(repo / "slrs", tmp_path / "slrs", ignore=skip)
    shutil.copytree(Path(__file__).resolve().parents[2] / "app", tmp_path / "app", ignore=skip)

    def keys() -> tuple[str, str]:
        return build_digest(tmp_path), cache.source_digest(*volumes.BUILD_SOURCES, root=tmp_path)

    key = keys()
    assert key == (build_digest(), cache.source_digest(*volumes.BUILD_SOURCES))  # the copy hashes as installed

    def edited(rel: str, text: str = "\n# edited\n") -> tuple[bool, bool]:
        """Which of the two keys an edit (or a new file) changes."""
        path = tmp_path / rel
        before = path.read_text() if path.exists() else None
        path.write_text((before or "") + text)
        try:
            now = keys()
        finally:
            if before is None:
                path.unlink()
            else:
                path.write_text(before)
        return now[0] != key[0], now[1] != key[1]

    assert edited("slrs/geometry/shapes/sphere.py") == (True, True)
    assert edited("slrs/geometry/shapes/cone.py", '"""A new shape type."""\n') == (True, True)
    assert edited("slrs/workspace.py") == (True, False)
    assert edited("slrs/spite/held_static.py") == (False, True)
    assert edited("app/panels/solver.py") == (False, False)
    assert edited("slrs/rearrange/solver.py") == (False, False)
    assert keys() == key


def test_a_process_needing_an_entry_being_built_waits_and_loads_it(cache_dir):
    """`building` holds the entry's lock: a second holder (another open file, as in another process) gets in
    only after the first has saved, and then loads what it saved instead of building it again."""
    import threading

    key = cache.make_key("shared")
    inside, release, got = threading.Event(), threading.Event(), {}

    def first() -> None:
        with cache.building("thing", key):
            inside.set()
            release.wait(10)
            cache.save("thing", key, {"a": np.arange(3)})

    def second() -> None:
        with cache.building("thing", key):
            got["data"] = cache.load("thing", key)

    a = threading.Thread(target=first)
    a.start()
    assert inside.wait(10)
    b = threading.Thread(target=second)
    b.start()
    b.join(0.3)
    assert b.is_alive() and "data" not in got  # waits while the first builds
    release.set()
    a.join(10)
    b.join(10)
    assert got["data"] is not None and got["data"]["a"].tolist() == [0, 1, 2]


def test_a_cache_folder_that_cannot_hold_locks_still_builds(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("SLRS_CACHE_DIR", str(blocker))
    with cache.building("thing", cache.make_key("x")):
        assert cache.load("thing", cache.make_key("x")) is None
