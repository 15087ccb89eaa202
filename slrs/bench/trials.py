"""Benchmark trials: a random problem (or a suite instance) solved by each planner, one row per planner.

Trials run in parallel processes (spawned, each loading the workspace and SPITE once from the cache that
`prepare_scene` fills), or on an existing Dask cluster; a progress bar counts them. `aggregate` summarises rows
per planner (success, medians and means of every metric); `write_rows` writes them as CSV and JSON. Table I
(slrs.bench.table1), the density sweep (slrs.bench.density) and the instance suite (slrs.bench.suite) are
built on these.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slrs.core.errors import SlrsError
from slrs.core.extras import require
from slrs.rearrange.registry import ALGORITHMS, STRATEGIES, needs_spite

if TYPE_CHECKING:  # the planner loads in the worker processes that run trials, not when the CLI starts
    from slrs.spite.labels import Spite
    from slrs.workspace import Workspace

# (metric key, label in the table); the first four are the paper's Table I rows.
METRICS = [
    ("reachability_prunes", "Reachability prunes"),
    ("motion_prunes", "Motion prunes"),
    ("spite_prunes", "SPITE prunes (sLRS: known to fail when generated, not validated)"),
    ("perturbations", "Perturbations"),
    ("total_s", "Time taken (s)"),
    ("motion_validations", "Motion validations (exact edge checks)"),
    ("action_validations", "Actions motion-validated"),
    ("roadmap_queries", "Roadmap queries"),
    ("plan_length", "Plan length (actions, solved trials)"),
]
EXTRA_METRICS = [  # in the aggregates and the density table, not in Table I
    ("excess_over_objects", "Plan length - objects to move"),
    ("excess_over_bound", "Plan length - lower bound"),
    ("buffer_moves", "Buffer moves"),
    ("excess_over_optimum", "Plan length - task optimum (trials where it was proven)"),
]
SOLVED_ONLY = {"plan_length", "excess_over_objects", "excess_over_bound", "buffer_moves", "excess_over_optimum"}


def _value(row: dict, key: str) -> float | None:
    if key == "excess_over_objects":
        return float(row["plan_length"]) - float(row["objects_to_move"]) if "objects_to_move" in row else None
    if key == "excess_over_bound":
        return float(row["plan_length"]) - float(row["lower_bound"]) if "lower_bound" in row else None
    if key == "excess_over_optimum":  # 0 (or absent): the run did not prove an optimum
        opt = float(row.get("task_optimum") or 0)
        return float(row["plan_length"]) - opt if opt > 0 else None
    return float(row[key]) if key in row else None

SET_SEED_STRIDE = 100_003  # trial t of seed set S runs on seed S * stride + t: sets with different S never share one
ROW_FIELDS = ["scene", "placements", "objects", "density", "trial", "seed", "algorithm", "solved", "reason",
              "reachability_prunes", "motion_prunes", "perturbations", "motion_validations", "action_validations",
              "roadmap_queries",
              "expansions", "candidates", "nodes", "plan_length", "search_s", "motion_s", "total_s", "start", "goal",
              "planner", "strategy", "reachability", "objects_to_move", "lower_bound", "buffer_moves", "instance",
              "shortened", "first_plan_length", "first_plan_s", "search_limit_prunes", "task_optimum",
              "learned_blockers", "learned_hard", "blocker_resets", "plan_repairs", "spite_prunes", "postprocessed",
              "postprocess_s", "postprocess_checks", "raw_motion_length", "motion_length"]


class BenchError(SlrsError):
    """A benchmark that cannot run as asked (bad options, unreachable Dask scheduler, unwritable folder)."""


@dataclass(frozen=True)
class Trial:
    """One random problem (or a suite instance), solved by every planner in `algorithms`.

    A planner is an algorithm with an optional strategy: "lrs", "slrs" (LRS's random
    perturbations), "slrs+spite", "lrs+buffers", ...
    """

    scene: str | None
    objects: int
    trial: int
    seed: int
    budget: float
    algorithms: tuple[str, ...] = ALGORITHMS
    reachability: str | None = None  # None: the scene's setting
    start: tuple[str, ...] | None = None  # a fixed instance's placements (else drawn from the seed)
    goal: tuple[str, ...] | None = None
    instance: str = ""
    max_expansions: int | None = None  # a count bound on each query's search besides the time budget
    postprocess: bool = False  # post-process the plans' motions (off: Table I measures the search, as the paper)


def parse_planner(planner: str) -> tuple[str, str]:
    """"slrs+spite" -> ("slrs", "spite"); "lrs" -> ("lrs", "random")."""
    alg, _, strategy = planner.partition("+")
    strategy = strategy or "random"
    if alg not in ALGORITHMS or strategy not in STRATEGIES:
        raise BenchError(f"planner {planner!r}: expected ALGORITHM[+STRATEGY] with ALGORITHM one of "
                         f"{', '.join(ALGORITHMS)} and STRATEGY one of {', '.join(STRATEGIES)}")
    return alg, strategy


_RESOURCES: dict[str | None, tuple[Workspace, Spite]] = {}  # per process: scene -> (workspace, SPITE), loaded once


def _resources(scene: str | None) -> tuple[Workspace, Spite]:
    if scene not in _RESOURCES:
        from slrs.spite.labels import Spite
        from slrs.workspace import load_workspace

        ws = load_workspace(scene)
        spite = Spite.build(ws)
        # SPITE's compiled kernel loads on its first query: pay that here, not in the first trial's budget
        spite.blocked_by_box(ws.scene.placed(0).aabb())
        _RESOURCES[scene] = (ws, spite)
    return _RESOURCES[scene]


def run_trial(trial: Trial) -> list[dict]:
    """Solve one trial's problem with each algorithm; one row per algorithm."""
    from slrs.rearrange.problem import problem_from_names, random_problem, usable_placements
    from slrs.rearrange.solver import Solver

    ws, spite = _resources(trial.scene)
    if trial.start is not None and trial.goal is not None:
        problem = problem_from_names(ws, list(trial.start), list(trial.goal))
    else:
        problem = random_problem(ws, trial.objects, trial.seed)
    P = len(usable_placements(ws))
    rows = []
    for planner in trial.algorithms:
        alg, strategy = parse_planner(planner)
        end = Solver(ws, problem, alg, trial.budget, seed=trial.seed,
                     spite=spite.fresh() if needs_spite(alg, strategy) else None,  # every trial starts alike
                     strategy=strategy, reachability=trial.reachability, max_expansions=trial.max_expansions,
                     postprocess=trial.postprocess).run()
        s = end.stats.to_dict()
        rows.append({"scene": ws.scene.name, "placements": P, "objects": trial.objects,
                     "density": round(trial.objects / P, 4), "trial": trial.trial, "seed": trial.seed,
                     **{k: s[k] for k in ROW_FIELDS if k in s and k != "reason"},
                     "algorithm": alg, "planner": planner, "instance": trial.instance, "reason": s["reason"],
                     "start": " ".join(problem.placement_names(problem.start)),
                     "goal": " ".join(problem.placement_names(problem.goal))})
    return rows


def _map(tasks: list[Trial], workers: int | None, scheduler: str | None) -> Iterator[list[dict]]:
    """Results of run_trial over tasks, in completion order."""
    if scheduler:
        from dask.distributed import Client  # the callers checked the extra is installed
        from dask.distributed import as_completed as dask_completed

        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError) as e:
            raise BenchError(f"cannot reach the Dask scheduler at {scheduler!r}: {e}") from None
        try:
            futures = client.map(run_trial, tasks, pure=False)
            for fut in dask_completed(futures):
                yield fut.result()
        finally:
            client.close()
        return
    workers = workers or os.cpu_count() or 1
    if workers < 1:
        raise BenchError(f"--workers must be at least 1, got {workers}")
    if workers == 1 or len(tasks) == 1:
        for t in tasks:
            yield run_trial(t)
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        for fut in as_completed([pool.submit(run_trial, t) for t in tasks]):
            yield fut.result()


def run_trials(tasks: list[Trial], workers: int | None, scheduler: str | None, quiet: bool) -> list[dict]:
    """Run every task with a progress bar; rows sorted by scene, objects, trial, algorithm."""
    from tqdm import tqdm

    rows: list[dict] = []
    with tqdm(total=len(tasks), desc="trials", unit="trial", disable=quiet, dynamic_ncols=True) as bar:
        for result in _map(tasks, workers, scheduler):
            rows.extend(result)
            bar.update(1)
    names = dict.fromkeys(ALGORITHMS + tuple(t for task in tasks for t in task.algorithms))
    order = {a: i for i, a in enumerate(names)}
    return sorted(rows, key=lambda r: (r["scene"], r["objects"], r["trial"], order.get(r["planner"], 99)))


def prepare_scene(scene: str | None, quiet: bool) -> str:
    """Build (or load) the workspace and SPITE once here, so workers only ever read the cache; the scene's name."""
    from slrs.core.progress import TqdmProgress
    from slrs.spite.labels import Spite
    from slrs.workspace import load_workspace

    progress = TqdmProgress(disable=quiet)
    ws = load_workspace(scene, progress=progress)
    Spite.build(ws, progress=progress)
    return ws.scene.name


def trial_tasks(scene: str | None, objects: int, trials: int, seed: int, budget: float,
                planners: tuple[str, ...] = ALGORITHMS, reachability: str | None = None,
                max_expansions: int | None = None, postprocess: bool = False) -> list[Trial]:
    """`trials` random problems of `objects` objects drawn from `seed` (trial_seed), each for every planner;
    the options checked, and one problem drawn here, so an impossible request fails before any trial runs."""
    from slrs.rearrange.problem import random_problem
    from slrs.workspace import load_workspace

    if trials < 1:
        raise BenchError(f"--trials must be at least 1, got {trials}")
    if budget <= 0:
        raise BenchError(f"--budget must be positive, got {budget}")
    ws = load_workspace(scene)
    random_problem(ws, objects, seed)  # fails here, once, with a clear message if impossible
    for p in planners:
        parse_planner(p)
    return [Trial(scene, objects, t, trial_seed(seed, t), budget, tuple(planners), reachability,
                  max_expansions=max_expansions, postprocess=postprocess) for t in range(trials)]


def trial_seed(seed: int, trial: int) -> int:
    """The problem and solver seed of trial `trial` in the set of trials drawn with `seed` (`--seed`)."""
    return seed * SET_SEED_STRIDE + trial


# -- aggregation and output -------------------------------------------------------------------


def aggregate(rows: Iterable[dict]) -> dict[str, dict]:
    """Per planner ("lrs", "slrs", "slrs+spite", ...): trials, success rate, and median/mean of every
    metric (plan length and its excess over the bounds over solved trials)."""
    out = {}
    rows = list(rows)
    for alg in dict.fromkeys(r.get("planner", r["algorithm"]) for r in rows):
        mine = [r for r in rows if r.get("planner", r["algorithm"]) == alg]
        if not mine:
            continue
        agg: dict[str, Any] = {"trials": len(mine), "solved": sum(bool(r["solved"]) for r in mine)}
        agg["success_rate"] = agg["solved"] / len(mine)
        for key, _ in METRICS + EXTRA_METRICS:
            raw = [_value(r, key) for r in mine if key not in SOLVED_ONLY or r["solved"]]
            vals = [v for v in raw if v is not None]
            agg[key] = {"median": statistics.median(vals) if vals else None,
                        "mean": statistics.fmean(vals) if vals else None}
        out[alg] = agg
    return out


def ratios(agg: dict[str, dict]) -> dict[str, float | None]:
    """sLRS / LRS of mean motion validations (edge checks and actions), motion prunes and time."""
    def r(key: str) -> float | None:
        if "lrs" not in agg or "slrs" not in agg:
            return None
        a, b = agg["lrs"][key]["mean"], agg["slrs"][key]["mean"]
        return None if not a else b / a

    return {"motion_validations": r("motion_validations"), "action_validations": r("action_validations"),
            "motion_prunes": r("motion_prunes"), "time": r("total_s")}


def fmt(x: float | None) -> str:
    """A table cell: "-" for no value, whole numbers as such, else two decimals."""
    if x is None:
        return "-"
    return f"{x:.0f}" if float(x).is_integer() and abs(x) >= 1 else f"{x:.2f}"


def write_rows(out: Path, stem: str, rows: list[dict], summary: dict, extra_fields: tuple[str, ...] = ()) -> None:
    """The per-trial rows as CSV (ROW_FIELDS, then `extra_fields`) and, with the summary, as JSON."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        with open(out / f"{stem}_trials.csv", "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=ROW_FIELDS + list(extra_fields))
            w.writeheader()
            w.writerows(rows)
        (out / f"{stem}_trials.json").write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    except OSError as e:
        raise BenchError(f"{out}: cannot write results ({e.strerror})") from None


def require_extras(args: argparse.Namespace, name: str) -> None:
    """Fail before running any trial if the plot or the Dask client could not be made."""
    require("bench", f"slrs bench {name} (its plot)", ["matplotlib"])
    if args.dask_scheduler:
        require("bench", "--dask-scheduler", ["dask", "distributed"])


def out_dir(args: argparse.Namespace, name: str) -> Path:
    """Where a benchmark writes its results: --out, else benchmarks/results/NAME."""
    return Path(args.out) if args.out else Path("benchmarks") / "results" / name

