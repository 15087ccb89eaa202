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
