"""The Table I runner: a small run in-process, the same trials on a local Dask cluster, and the density sweep."""

from __future__ import annotations

import argparse
import csv
import json
import statistics

import pytest

from slrs.bench.density import run_density
from slrs.bench.table1 import aggregate, run_table1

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


@pytest.mark.slow
def test_table1_writes_rows_table_and_plot_that_agree(local_run, capsys) -> None:
    out, data = local_run
    rows = data["rows"]
    assert len(rows) == 6 and {r["algorithm"] for r in rows} == {"lrs", "slrs"}
    with open(out / "table1_trials.csv") as f:
        csv_rows = list(csv.DictReader(f))
    assert [(r["trial"], r["algorithm"], r["motion_validations"]) for r in csv_rows] == \
        [(str(r["trial"]), r["algorithm"], str(r["motion_validations"])) for r in rows]
    # the shortening pass's and the named blockers' counters are row columns too (0 for LRS's random strategy)
    assert all(r["task_optimum"] == r["learned_blockers"] == r["blocker_resets"] == 0 for r in rows)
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


@pytest.mark.slow
def test_the_same_trials_on_a_local_dask_cluster_give_the_same_rows(local_run, tmp_path) -> None:
    from dask.distributed import LocalCluster

    _, data = local_run
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        assert run_table1(_args(tmp_path, dask_scheduler=cluster.scheduler_address)) == 0
    rows = json.loads((tmp_path / "table1_trials.json").read_text())["rows"]
    key = lambda rs: [tuple(r[k] for k in DETERMINISTIC) for r in rs]  # noqa: E731
    assert key(rows) == key(data["rows"])


def _read_ompl_log(path) -> tuple[dict, dict[str, list[dict]]]:
    """An independent reader of OMPL's benchmark log grammar: header values and, per planner, its runs."""
    lines = path.read_text().splitlines()
    it = iter(lines)
    head = {"version": next(it), "experiment": next(it).split()[-1], "host": next(it), "date": next(it)}
    for _ in range(2):  # setup and cpu info
        assert next(it) == "<<<|"
        while next(it) != "|>>>":
            pass
    for key in ("seed", "time_limit", "memory", "runs", "total_s", "enums", "planners"):
        head[key] = float(next(it).split()[0])
    planners = {}
    for _ in range(int(head["planners"])):
        name = next(it)
        for _ in range(int(next(it).split()[0])):
            next(it)
        props = [" ".join(next(it).split()[:-1]) for _ in range(int(next(it).split()[0]))]
        runs = []
        for _ in range(int(next(it).split()[0])):
            cells = next(it).split("; ")[:-1]
            assert len(cells) == len(props)
            runs.append(dict(zip(props, cells)))
        assert next(it) == "."
        planners[name] = runs
    return head, planners


@pytest.mark.slow
def test_density_sweep_reports_ratios_per_object_count(tmp_path, capsys) -> None:
    args = _args(tmp_path, trials=2, objects=[2, 4], large_scene=None, planners=["lrs", "slrs", "lrs+buffers"])
    assert run_density(args) == 0
    rec = json.loads(capsys.readouterr().out)
    configs = rec["configs"]
    assert [c["objects"] for c in configs] == [2, 4]
    for c in configs:
        mine = [r for r in rec["rows"] if r["objects"] == c["objects"]]
        mean = {a: statistics.fmean(r["motion_validations"] for r in mine if r["planner"] == a)
                for a in ("lrs", "slrs")}
        assert c["ratio_motion_validations"] == pytest.approx(mean["slrs"] / mean["lrs"])
        assert c["density"] == pytest.approx(c["objects"] / 16, abs=1e-4)
    assert {(p["objects"], p["planner"]) for p in rec["planners"]} == {(n, p) for n in (2, 4)
                                                                        for p in ("lrs", "slrs", "lrs+buffers")}
    for p in rec["planners"]:
        mine = [r for r in rec["rows"] if r["objects"] == p["objects"] and r["planner"] == p["planner"]]
        assert p["solved"] == sum(r["solved"] for r in mine)
        solved = [r for r in mine if r["solved"]]
        if solved:
            assert p["mean_excess_over_bound"] == pytest.approx(
                statistics.fmean(r["plan_length"] - r["lower_bound"] for r in solved))
            assert all(r["plan_length"] >= r["lower_bound"] >= r["objects_to_move"] for r in solved)
    md = (tmp_path / "density.md").read_text()
    assert (tmp_path / "density.png").exists() and "| shelf_3x6 | 4 |" in md and "lrs+buffers" in md
    # The OMPL benchmark log holds the same runs, with the counters as run properties.
    head, planners = _read_ompl_log(tmp_path / "ompl" / "shelf_3x6_04.log")
    assert head["experiment"] == "shelf_3x6_04objects" and head["time_limit"] == 30.0 and head["runs"] == 2
    assert list(planners) == ["lrs", "slrs", "lrs+buffers"]
    rows4 = [r for r in rec["rows"] if r["objects"] == 4]
    for name, runs in planners.items():
        mine = [r for r in rows4 if r["planner"] == name]
        assert [int(x["motion prunes"]) for x in runs] == [r["motion_prunes"] for r in mine]
        assert [int(x["exact edge checks"]) for x in runs] == [r["motion_validations"] for r in mine]
        assert [x["solved"] == "1" for x in runs] == [bool(r["solved"]) for r in mine]
        assert [float(x["time"]) for x in runs] == pytest.approx([r["total_s"] for r in mine])


@pytest.mark.slow
def test_suite_runs_committed_instances_and_refuses_bad_files(tmp_path, capsys) -> None:
    from slrs.bench.suite import INSTANCES_DIR, load_instances, run
    from slrs.bench.table1 import BenchError

    doc = load_instances(INSTANCES_DIR / "shelf_3x6_03objects.json")
    assert doc["objects"] == 3 and len(doc["instances"]) == 20
    assert all(i["lower_bound"]["approach"] >= i["lower_bound"]["grasp"] >= i["objects_to_move"] == 3
               for i in doc["instances"])
    args = argparse.Namespace(instances=[str(INSTANCES_DIR / "shelf_3x6_03objects.json")], planners=["lrs+buffers"],
                              reachability=None, budget=30.0, limit=2, workers=1, dask_scheduler=None,
                              out=str(tmp_path), generate=False, json=True)
    assert run(args) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["instance"] for r in rows] == ["shelf_3x6-03-00", "shelf_3x6-03-01"]
    assert [r["start"].split() for r in rows] == [i["start"] for i in doc["instances"][:2]]
    assert [r["lower_bound"] for r in rows] == [i["lower_bound"]["approach"] for i in doc["instances"][:2]]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**doc, "instances": [{"start": ["r0c0"], "goal": ["r0c1"]}]}))
    with pytest.raises(BenchError, match=r"bad.json: field instances\[0\].start: expected 3 placement names"):
        load_instances(bad)
    bad.write_text("{")
    with pytest.raises(BenchError, match="bad.json: not JSON"):
        load_instances(bad)


def test_suite_task_only_plans_or_proves_impossible(tmp_path, capsys) -> None:
    """--task-only: the staged planner alone; instance 13 of the 12-object file is frozen (proved impossible)."""
    from slrs.bench.suite import INSTANCES_DIR, load_instances, run

    doc = json.loads((INSTANCES_DIR / "shelf_3x6_12objects.json").read_text())
    doc["instances"] = [doc["instances"][0], doc["instances"][13]]
    path = tmp_path / "two.json"
    path.write_text(json.dumps(doc))
    assert len(load_instances(path)["instances"]) == 2
    args = argparse.Namespace(instances=[str(path)], planners=["lrs"], reachability=None, budget=None, limit=None,
                              workers=1, dask_scheduler=None, out=str(tmp_path / "out"), generate=False, json=True,
                              task_only=True)
    assert run(args) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [(r["solved"], r["impossible"]) for r in rows] == [(True, False), (False, True)]
    assert rows[0]["plan_length"] >= rows[0]["lower_bound"] >= 12
    assert rows[0]["goal_by_goal_length"] >= rows[0]["lower_bound"] and rows[1]["goal_by_goal_length"] is None
    md = (tmp_path / "out" / "task_only.md").read_text()
    assert "| shelf_3x6 | 12 | approach | 1/2 | 1 |" in md and "Goal-by-goal alone" in md


def test_suite_task_only_optimal_reports_optima_beside_the_staged_plans(tmp_path, capsys) -> None:
    """--task-only --optimal: 9-object instances 3 and 19 have optima 13 and 12 under the approach tables
    (A* over the same task model); never longer than the staged plan, never below the bound. Without
    --task-only the option is refused."""
    from slrs.bench.suite import INSTANCES_DIR, run
    from slrs.bench.table1 import BenchError

    doc = json.loads((INSTANCES_DIR / "shelf_3x6_09objects.json").read_text())
    doc["instances"] = [doc["instances"][3], doc["instances"][19]]
    path = tmp_path / "two.json"
    path.write_text(json.dumps(doc))
    args = argparse.Namespace(instances=[str(path)], planners=["lrs"], reachability=None, budget=None, limit=None,
                              workers=1, dask_scheduler=None, out=str(tmp_path / "out"), generate=False, json=True,
                              task_only=True, optimal=50_000)
    assert run(args) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["optimum"] for r in rows] == [13, 12]
    assert all(r["lower_bound"] <= r["optimum"] == r["optimum_bound"] <= r["plan_length"] for r in rows)
    assert "| 2/2 | 12.50 |" in (tmp_path / "out" / "task_only.md").read_text()
    args.task_only = False
    with pytest.raises(BenchError, match="--optimal 50000: only with --task-only"):
        run(args)


SEEDS_BOUND = dict(trials=2, workers=1, budget=1000.0, max_expansions=4000)  # counts bound the work, not seconds


@pytest.fixture(scope="module")
def seeds_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("table1_seeds")
    assert run_table1(_args(out, seeds=[0, 1], **SEEDS_BOUND)) == 0
    return out, json.loads((out / "table1_trials.json").read_text())


def test_seeds_runs_one_set_per_seed_with_the_trials_of_that_seed(seeds_run, tmp_path) -> None:
    from slrs.bench.table1 import trial_seed

    out, data = seeds_run
    rows, summary = data["rows"], data["summary"]
    assert len(rows) == 8 and summary["seeds"] == [0, 1] and summary["seed"] == 0
    assert [r["seed_set"] for r in rows] == [0] * 4 + [1] * 4
    assert {r["seed"] for r in rows if r["seed_set"] == 1} == {trial_seed(1, 0), trial_seed(1, 1)}
    # `--seeds 0 1`'s first set is exactly what `--seed 0` runs
    assert run_table1(_args(tmp_path, seed=0, **SEEDS_BOUND)) == 0
    single = json.loads((tmp_path / "table1_trials.json").read_text())
    key = lambda rs: [tuple(r[k] for k in DETERMINISTIC) for r in rs]  # noqa: E731
    assert key(single["rows"]) == key(rows[:4])
    counts = lambda agg: {a: {k: v for k, v in d.items() if k != "total_s"} for a, d in agg.items()}  # noqa: E731
    assert counts(single["summary"]["seed_sets"][0]["aggregates"]) == counts(summary["seed_sets"][0]["aggregates"])
    assert single["summary"]["aggregates"] == single["summary"]["seed_sets"][0]["aggregates"]
    with open(out / "table1_trials.csv") as f:
        assert [r["seed_set"] for r in csv.DictReader(f)] == [str(r["seed_set"]) for r in rows]


def test_seeds_reports_each_set_and_the_spread_across_sets(seeds_run) -> None:
    out, data = seeds_run
    rows, summary = data["rows"], data["summary"]
    sets, across = summary["seed_sets"], summary["across_sets"]
    assert [s["seed"] for s in sets] == [0, 1] and across["seeds"] == [0, 1]
    assert summary["aggregates"] == json.loads(json.dumps(aggregate(rows)))  # over all 4 trials
    for s in sets:
        assert s["aggregates"] == json.loads(json.dumps(aggregate([r for r in rows if r["seed_set"] == s["seed"]])))
    for alg in ("lrs", "slrs"):
        for key in ("motion_prunes", "action_validations", "total_s"):
            means = [s["aggregates"][alg][key]["mean"] for s in sets]
            got = across["aggregates"][alg][key]
            assert got["mean"] == pytest.approx(statistics.fmean(means))
            assert got["std"] == pytest.approx(statistics.stdev(means))
            assert (got["min"], got["max"], got["sets"]) == (min(means), max(means), 2)
        rates = [s["aggregates"][alg]["success_rate"] for s in sets]
        assert across["aggregates"][alg]["success_rate"]["mean"] == pytest.approx(statistics.fmean(rates))
    lrs_av = across["aggregates"]["lrs"]["action_validations"]["mean"]
    slrs_av = across["aggregates"]["slrs"]["action_validations"]["mean"]
    assert across["ratios_of_means"]["action_validations"] == pytest.approx(slrs_av / lrs_av)
    md = (out / "table1.md").read_text()
    assert "## Per seed set (2 sets of 2 trials)" in md and "| across 2 sets: mean ± std (min-max) |" in md
    assert md.count("\n| 0 | 2 | ") == 1 and md.count("\n| 1 | 2 | ") == 1
    assert "LRS (ours, mean of 2 seed sets)" in md


def test_seeds_refuses_a_seed_set_twice(tmp_path) -> None:
    from slrs.bench.table1 import BenchError

    with pytest.raises(BenchError, match="--seeds"):
        run_table1(_args(tmp_path, seeds=[3, 3], **SEEDS_BOUND))


def test_paper_table_sits_beside_ours_with_both_ratios() -> None:
    from slrs.bench.table1 import paper_markdown, table1_markdown

    def m(v: float) -> dict:
        return {"mean": v, "median": v}

    ours = {"lrs": {"reachability_prunes": m(10.0), "motion_prunes": m(2.0), "action_validations": m(8.0),
                    "motion_validations": m(40.0), "perturbations": m(1.0), "total_s": m(4.0)},
            "slrs": {"reachability_prunes": m(10.0), "motion_prunes": m(1.0), "action_validations": m(6.0),
                     "motion_validations": m(10.0), "perturbations": m(0.5), "total_s": m(5.0)}}
    md = paper_markdown(ours)
    lines = md.splitlines()
    assert lines[0].startswith("| Metric (mean per query) | Paper LRS | Paper sLRS | Paper sLRS/LRS | LRS (ours) |")
    row = {line.split(" | ")[0].lstrip("| "): line for line in lines[2:]}
    # the paper's means and ratios (Table I), ours and ours' ratios
    assert row["Motion prunes"] == "| Motion prunes | 2.17 | 1.85 | 0.85 | 2 | 1 | 0.50 |"
    assert row["Time taken (s)"] == "| Time taken (s) | 17.20 | 16.12 | 0.94 | 4 | 5 | 1.25 |"
    assert row["Reachability prunes"] == "| Reachability prunes | 18.42 | 18.36 | 1.00 | 10 | 10 | 1 |"
    assert row["Motion validations (ours: actions motion-validated)"] == \
        "| Motion validations (ours: actions motion-validated) | - | - | 0.85 (text: 15% fewer) | 8 | 6 | 0.75 |"
    assert row["Exact edge checks (ours only)"] == "| Exact edge checks (ours only) | - | - | - | 40 | 10 | 0.25 |"
    assert row["Perturbations"] == "| Perturbations | 3.17 | 3.17 | 1 | 1 | 0.50 | 0.50 |"
    assert "mean of 3 seed sets" in paper_markdown(ours, sets=3)
    # Table I's Markdown carries it, with the paper's medians
    agg = {a: {**{k: m(v["mean"]) for k, v in ours[a].items()}, "plan_length": m(3.0), "spite_prunes": m(0.0),
               "roadmap_queries": m(1.0), "trials": 1, "solved": 1, "success_rate": 1.0} for a in ours}
    full = table1_markdown(agg, "t")
    assert md.rstrip("\n") in full and "| Motion prunes | 0.50 | 0.00 |" in full and "Per seed set" not in full
