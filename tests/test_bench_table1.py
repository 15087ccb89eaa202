"""The Table I runner: a small run in-process, the same trials on a local Dask cluster, and the density sweep."""

from __future__ import annotations

import argparse
import csv
import json
import statistics

import pytest

from slrs.bench.table1 import aggregate, run_density, run_table1

DETERMINISTIC = ("trial", "seed", "algorithm", "solved", "reachability_prunes", "motion_prunes", "perturbations",
                 "motion_validations", "roadmap_queries", "plan_length", "start", "goal")


def _args(tmp_path, **kw) -> argparse.Namespace:
    base = dict(scene=None, trials=3, seed=0, workers=1, dask_scheduler=None, budget=30.0,
                out=str(tmp_path), json=True)
    base.update(kw)
    return argparse.Namespace(**base)


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1")
    assert run_table1(_args(out)) == 0
    return out, json.loads((out / "table1_trials.json").read_text())


def test_table1_writes_rows_table_and_plot_that_agree(local_run, capsys) -> None:
    out, data = local_run
    rows = data["rows"]
    assert len(rows) == 6 and {r["algorithm"] for r in rows} == {"lrs", "slrs"}
    with open(out / "table1_trials.csv") as f:
        csv_rows = list(csv.DictReader(f))
    assert [(r["trial"], r["algorithm"], r["motion_validations"]) for r in csv_rows] == \
        [(str(r["trial"]), r["algorithm"], str(r["motion_validations"])) for r in rows]
    # Both algorithms saw the same problem in every trial, and every trial ended solved or out of budget.
    for t in range(3):
        pair = [r for r in rows if r["trial"] == t]
        assert pair[0]["start"] == pair[1]["start"] and pair[0]["goal"] == pair[1]["goal"]
        assert all(r["solved"] or r["reason"] for r in pair)
    agg = data["summary"]["aggregates"]
    for alg in ("lrs", "slrs"):
        vals = [r["motion_validations"] for r in rows if r["algorithm"] == alg]
        assert agg[alg]["motion_validations"]["mean"] == pytest.approx(statistics.fmean(vals))
        assert agg[alg]["motion_validations"]["median"] == pytest.approx(statistics.median(vals))
    assert agg == json.loads(json.dumps(aggregate(rows)))
    md = (out / "table1.md").read_text()
    assert "| Reachability prunes |" in md and "| Time taken (s) |" in md and "Paper" in md
    assert (out / "table1.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_same_trials_on_a_local_dask_cluster_give_the_same_rows(local_run, tmp_path) -> None:
    from dask.distributed import LocalCluster

    _, data = local_run
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        assert run_table1(_args(tmp_path, dask_scheduler=cluster.scheduler_address)) == 0
    rows = json.loads((tmp_path / "table1_trials.json").read_text())["rows"]
    key = lambda rs: [tuple(r[k] for k in DETERMINISTIC) for r in rs]  # noqa: E731
    assert key(rows) == key(data["rows"])


def test_density_sweep_reports_ratios_per_object_count(tmp_path, capsys) -> None:
    args = _args(tmp_path, trials=2, objects=[2, 4], large_scene=None)
    assert run_density(args) == 0
    rec = json.loads(capsys.readouterr().out)
    configs = rec["configs"]
    assert [c["objects"] for c in configs] == [2, 4]
    for c in configs:
        mine = [r for r in rec["rows"] if r["objects"] == c["objects"]]
        mean = {a: statistics.fmean(r["motion_validations"] for r in mine if r["algorithm"] == a) for a in ("lrs", "slrs")}
        assert c["ratio_motion_validations"] == pytest.approx(mean["slrs"] / mean["lrs"])
        assert c["density"] == pytest.approx(c["objects"] / 16, abs=1e-4)
    assert (tmp_path / "density.png").exists() and "| shelf_3x6 | 4 |" in (tmp_path / "density.md").read_text()
