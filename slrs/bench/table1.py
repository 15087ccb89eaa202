"""`slrs bench table1` and `slrs bench density`: the paper's experiment (Sec. III, Table I) and a density sweep.

Each trial draws a random problem (distinct random starts and goals among the
graspable placements) and runs LRS and then sLRS on it in the same process, so
both see the same problem and the same machine load. Trials run in parallel
processes, or on an existing Dask cluster. Results: per-trial rows (CSV and
JSON), the table (Markdown) and a plot (PNG) in the output folder.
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
from slrs.rearrange.registry import ALGORITHMS, DEFAULT_PLANNERS, STRATEGIES, needs_spite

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


PAPER_TABLE1 = {  # Markowicz et al., Table I: (LRS median, LRS mean, sLRS median, sLRS mean)
    "reachability_prunes": (5, 18.42, 4, 18.36),
    "motion_prunes": (0.5, 2.17, 0, 1.85),
    "perturbations": (0.5, 3.17, 0, 3.17),
    "total_s": (8.75, 17.20, 8.68, 16.12),
}
# The paper's text (Sec. III) gives motion validations only as a ratio: "a 15% decrease in the average number of
# motion validations" for sLRS. Ours counts them as actions motion-validated.
PAPER_VALIDATION_RATIO = 0.85
PAPER_SIDE_BY_SIDE = [  # (our metric key, label, the paper's Table I row or None)
    ("reachability_prunes", "Reachability prunes", "reachability_prunes"),
    ("motion_prunes", "Motion prunes", "motion_prunes"),
    ("action_validations", "Motion validations (ours: actions motion-validated)", None),
    ("motion_validations", "Exact edge checks (ours only)", None),
    ("perturbations", "Perturbations", "perturbations"),
    ("total_s", "Time taken (s)", "total_s"),
]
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


def _prepare(scene: str | None, quiet: bool) -> str:
    """Build (or load) the workspace and SPITE once here, so workers only ever read the cache; the scene's name."""
    from slrs.core.progress import TqdmProgress
    from slrs.spite.labels import Spite
    from slrs.workspace import load_workspace

    progress = TqdmProgress(disable=quiet)
    ws = load_workspace(scene, progress=progress)
    Spite.build(ws, progress=progress)
    return ws.scene.name


def _tasks(scene: str | None, objects: int, trials: int, seed: int, budget: float,
           planners: tuple[str, ...] = ALGORITHMS, reachability: str | None = None,
           max_expansions: int | None = None, postprocess: bool = False) -> list[Trial]:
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


def _spread(vals: list[float]) -> dict[str, float | None]:
    """Mean, sample standard deviation (None for fewer than two values), min and max of per-set values."""
    if not vals:
        return {"mean": None, "std": None, "min": None, "max": None, "sets": 0}
    return {"mean": statistics.fmean(vals), "std": statistics.stdev(vals) if len(vals) > 1 else None,
            "min": min(vals), "max": max(vals), "sets": len(vals)}


def across_sets(sets: list[dict]) -> dict[str, Any]:
    """How much each set's numbers depend on the draw: the spread of the per-set means over seed sets.

    `sets` are `seed_sets` entries ({"seed", "aggregates", "ratios_slrs_over_lrs"}). Per planner: the
    success rate and every metric's per-set mean, summarised as mean, std, min and max over the sets;
    the same for the per-set sLRS/LRS ratios; and the ratios of the across-set means.
    """
    planners = list(dict.fromkeys(a for s in sets for a in s["aggregates"]))
    aggs: dict[str, dict] = {}
    for alg in planners:
        mine = [s["aggregates"][alg] for s in sets if alg in s["aggregates"]]
        per: dict[str, Any] = {"success_rate": _spread([a["success_rate"] for a in mine]),
                               "solved": _spread([float(a["solved"]) for a in mine])}
        for key, _ in METRICS + EXTRA_METRICS:
            per[key] = _spread([a[key]["mean"] for a in mine if a[key]["mean"] is not None])
        aggs[alg] = per
    keys = list(dict.fromkeys(k for s in sets for k in s["ratios_slrs_over_lrs"]))
    set_ratios = {k: _spread([s["ratios_slrs_over_lrs"][k] for s in sets
                              if s["ratios_slrs_over_lrs"].get(k) is not None]) for k in keys}
    return {"seeds": [s["seed"] for s in sets], "aggregates": aggs, "ratios_slrs_over_lrs": set_ratios,
            "ratios_of_means": ratios(aggs)}


def split_sets(rows: list[dict], seeds: list[int], trials: int) -> list[dict]:
    """The rows of each seed set (trial seeds as `trial_seed` makes them), aggregated: one entry per seed."""
    owner = {trial_seed(s, t): s for s in seeds for t in range(trials)}
    out = []
    for s in seeds:
        mine = [r for r in rows if owner.get(int(r["seed"])) == s]
        agg = aggregate(mine)
        out.append({"seed": s, "trials": trials, "aggregates": agg, "ratios_slrs_over_lrs": ratios(agg)})
    return out


def _fmt(x: float | None) -> str:
    if x is None:
        return "-"
    return f"{x:.0f}" if float(x).is_integer() and abs(x) >= 1 else f"{x:.2f}"


def _fmt_spread(d: dict[str, float | None]) -> str:
    """"2.31 ± 0.40 (1.80-2.90)" over several sets, "2.31" over one."""
    if d.get("mean") is None:
        return "-"
    if d.get("std") is None:
        return _fmt(d["mean"])
    return f"{d['mean']:.2f} ± {d['std']:.2f} ({d['min']:.2f}-{d['max']:.2f})"


def seed_sets_markdown(sets: list[dict], across: dict[str, Any]) -> str:
    """Each seed set's means (motion prunes, actions validated, solved, time) and their spread across sets."""
    lines = ["| Seed set | Trials | LRS motion prunes | sLRS motion prunes | LRS actions validated | "
             "sLRS actions validated | sLRS/LRS actions | LRS solved | sLRS solved | LRS time (s) | sLRS time (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]

    def mean(agg: dict, alg: str, key: str) -> str:
        return _fmt(agg[alg][key]["mean"]) if alg in agg else "-"

    for s in sets:
        a = s["aggregates"]
        solved = [f"{a[x]['solved']}/{a[x]['trials']}" if x in a else "-" for x in ALGORITHMS]
        lines.append(f"| {s['seed']} | {s['trials']} | {mean(a, 'lrs', 'motion_prunes')} | "
                     f"{mean(a, 'slrs', 'motion_prunes')} | {mean(a, 'lrs', 'action_validations')} | "
                     f"{mean(a, 'slrs', 'action_validations')} | "
                     f"{_fmt(s['ratios_slrs_over_lrs']['action_validations'])} | {solved[0]} | {solved[1]} | "
                     f"{mean(a, 'lrs', 'total_s')} | {mean(a, 'slrs', 'total_s')} |")
    agg = across["aggregates"]

    def sp(alg: str, key: str) -> str:
        return _fmt_spread(agg[alg][key]) if alg in agg else "-"

    lines.append(f"| across {len(sets)} sets: mean ± std (min-max) | | {sp('lrs', 'motion_prunes')} | "
                 f"{sp('slrs', 'motion_prunes')} | {sp('lrs', 'action_validations')} | "
                 f"{sp('slrs', 'action_validations')} | "
                 f"{_fmt_spread(across['ratios_slrs_over_lrs']['action_validations'])} | "
                 f"{sp('lrs', 'success_rate')} | {sp('slrs', 'success_rate')} | "
                 f"{sp('lrs', 'total_s')} | {sp('slrs', 'total_s')} |")
    return "\n".join(lines) + "\n"


def paper_markdown(means: dict[str, dict], sets: int = 1) -> str:
    """The paper's Table I means beside ours, each with its sLRS/LRS ratio.

    `means` is per algorithm {metric: {"mean": ...}}: one set's aggregates, or the across-set means.
    """
    head = "ours" if sets == 1 else f"ours, mean of {sets} seed sets"
    lines = ["| Metric (mean per query) | Paper LRS | Paper sLRS | Paper sLRS/LRS | "
             f"LRS ({head}) | sLRS ({head}) | sLRS/LRS ({head}) |", "|---|---|---|---|---|---|---|"]
    ours = ratios(means)
    ours_ratio = {"motion_prunes": ours["motion_prunes"], "action_validations": ours["action_validations"],
                  "motion_validations": ours["motion_validations"], "total_s": ours["time"]}
    for key, label, paper_key in PAPER_SIDE_BY_SIDE:
        if paper_key is not None:
            pl, ps = PAPER_TABLE1[paper_key][1], PAPER_TABLE1[paper_key][3]
            paper = [_fmt(pl), _fmt(ps), _fmt(ps / pl if pl else None)]
        elif key == "action_validations":
            paper = ["-", "-", f"{PAPER_VALIDATION_RATIO:.2f} (text: 15% fewer)"]
        else:
            paper = ["-", "-", "-"]
        mine = [_fmt(means[a][key]["mean"]) if a in means else "-" for a in ALGORITHMS]
        if key in ours_ratio:
            r = ours_ratio[key]
        else:
            a, b = (means[x][key]["mean"] if x in means else None for x in ALGORITHMS)
            r = b / a if a and b is not None else None
        lines.append(f"| {label} | " + " | ".join(paper + mine + [_fmt(r)]) + " |")
    return "\n".join(lines) + "\n"


def table1_markdown(agg: dict[str, dict], title: str, sets: list[dict] | None = None,
                    across: dict[str, Any] | None = None) -> str:
    """Table I over all trials; with several seed sets, each set's means and their spread; the paper beside ours."""
    lines = [f"# {title}", "", "| Metric | LRS median | LRS mean | sLRS median | sLRS mean |", "|---|---|---|---|---|"]
    for key, label in METRICS:
        cells = [_fmt(agg.get(a, {}).get(key, {}).get(s)) for a in ALGORITHMS for s in ("median", "mean")]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("| Success rate | " + " | ".join(
        f"{agg[a]['solved']}/{agg[a]['trials']}" if a in agg else "-" for a in ALGORITHMS for _ in (0, 1)) + " |")
    rat = ratios(agg)
    lines += ["", f"sLRS / LRS: mean motion validations {_fmt(rat['motion_validations'])} (edge checks), "
                  f"{_fmt(rat['action_validations'])} (actions), mean motion prunes {_fmt(rat['motion_prunes'])}, "
                  f"mean time {_fmt(rat['time'])}."]
    means: dict[str, dict] = agg
    if sets and across and len(sets) > 1:
        lines += ["", f"## Per seed set ({len(sets)} sets of {sets[0]['trials']} trials)", "",
                  seed_sets_markdown(sets, across).rstrip("\n")]
        means = across["aggregates"]
    lines += ["", "## Beside the paper (Markowicz et al., Table I; a different machine and planner library)", "",
              paper_markdown(means, len(sets) if sets else 1).rstrip("\n"),
              "", "The paper's medians:", "",
              "| Metric | LRS median | sLRS median |", "|---|---|---|"]
    for key, label in METRICS:
        if key in PAPER_TABLE1:
            lines.append(f"| {label} | {_fmt(PAPER_TABLE1[key][0])} | {_fmt(PAPER_TABLE1[key][2])} |")
    return "\n".join(lines) + "\n"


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


def plot_table1(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 3, figsize=(13, 10))
    keys = METRICS + [("solved", "Solved (share of trials)")]
    for ax, (key, label) in zip(axes.ravel(), keys):
        data = [[float(r[key]) for r in rows if r["algorithm"] == a and (key != "plan_length" or r["solved"])]
                for a in ALGORITHMS]
        if key == "solved":
            ax.bar(["LRS", "sLRS"], [sum(d) / max(1, len(d)) for d in data], color=["#888", "#2a7ab9"])
            ax.set_ylim(0, 1.05)
        else:
            ax.boxplot(data, showmeans=True)
            ax.set_xticks([1, 2], ["LRS", "sLRS"])
        ax.set_title(label, fontsize=10)
    n = sum(r["algorithm"] == ALGORITHMS[0] for r in rows)  # trials, over every seed set
    fig.suptitle(f"LRS vs sLRS on {n} random trials ({rows[0]['objects']} objects, {rows[0]['scene']}); "
                 "triangles are means")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _require_extras(args: argparse.Namespace, name: str) -> None:
    """Fail before running any trial if the plot or the Dask client could not be made."""
    require("bench", f"slrs bench {name} (its plot)", ["matplotlib"])
    if args.dask_scheduler:
        require("bench", "--dask-scheduler", ["dask", "distributed"])


def _out_dir(args: argparse.Namespace, name: str) -> Path:
    return Path(args.out) if args.out else Path("benchmarks") / "results" / name


plan_summary_dir = _out_dir  # for the suite


def run_table1(args: argparse.Namespace) -> int:
    """`slrs bench table1`: LRS and sLRS on the same random 3-object trials; the paper's Table I.

    With `--seeds S1 S2 ...` it runs one set of `--trials` trials per seed (each set the trials `--seed S`
    runs) and reports every set's means and their spread across sets, besides the table over all trials.
    """
    _require_extras(args, "table1")
    scene = args.scene
    seeds = list(getattr(args, "seeds", None) or [args.seed])
    if len(set(seeds)) != len(seeds):
        raise BenchError(f"--seeds: each seed set once, got {' '.join(map(str, seeds))}")
    _prepare(scene, args.json)
    strategy = getattr(args, "strategy", "random")
    planners = tuple(a if strategy == "random" else f"{a}+{strategy}" for a in ALGORITHMS)
    reach = getattr(args, "reachability", None)
    limit = getattr(args, "max_expansions", None)
    post = bool(getattr(args, "postprocess", False))
    tasks = [t for s in seeds for t in _tasks(scene, 3, args.trials, s, args.budget, planners, reach, limit, post)]
    order = {trial_seed(s, t): (i, s) for i, s in enumerate(seeds) for t in range(args.trials)}
    rows = run_trials(tasks, args.workers, args.dask_scheduler, args.json)
    rows = sorted(({**r, "seed_set": order[r["seed"]][1]} for r in rows), key=lambda r: order[r["seed"]][0])
    if strategy != "random":  # Table I's columns are the algorithms
        rows = [{**r, "planner": r["algorithm"]} for r in rows]
    agg = aggregate(rows)
    mode = rows[0]["reachability"]
    sets = split_sets(rows, seeds, args.trials)
    across = across_sets(sets)
    summary = {"scene": rows[0]["scene"], "objects": 3, "trials": args.trials, "seed": seeds[0],
               "budget_s": args.budget, "reachability": mode, "strategy": strategy,
               "aggregates": agg, "ratios_slrs_over_lrs": ratios(agg), "seeds": seeds,
               "seed_sets": sets, "across_sets": across}
    out = _out_dir(args, "table1")
    write_rows(out, "table1", rows, summary, extra_fields=("seed_set",))
    drawn = f"seed {seeds[0]}" if len(seeds) == 1 else f"seed sets {' '.join(map(str, seeds))}"
    total = args.trials * len(seeds)
    md = table1_markdown(agg, f"Table I: LRS vs sLRS, {total} trials, 3 objects on {rows[0]['scene']} "
                              f"({drawn}, budget {args.budget:g} s, reachability {mode}, "
                              f"strategy {strategy})", sets, across)
    (out / "table1.md").write_text(md)
    plot_table1(rows, out / "table1.png")
    if args.json:
        print(json.dumps({**summary, "out": str(out), "rows": rows}))
    else:
        if strategy == "random":
            print("strategy random: LRS's random perturbations, the paper's experiment and Table I's default "
                  "(slrs plan, the library's Solver and the workbench default to auto)")
        print(md)
        print(f"results in {out}/ (table1_trials.csv, table1_trials.json, table1.md, table1.png)")
    return 0


# -- density sweep ----------------------------------------------------------------------------


PLANNER_METRICS = [  # the density table's columns: (key, label, statistic)
    ("total_s", "Time mean (s)", "mean"), ("total_s", "Time median (s)", "median"),
    ("plan_length", "Plan length", "mean"), ("excess_over_objects", "Plan - objects", "mean"),
    ("excess_over_bound", "Plan - bound", "mean"), ("excess_over_optimum", "Plan - optimum", "mean"),
    ("motion_prunes", "Motion prunes", "mean"),
    ("motion_validations", "Exact edge checks", "mean"), ("action_validations", "Actions validated", "mean"),
    ("perturbations", "Perturbations", "mean"),
]


def planner_summary(rows: list[dict]) -> list[dict]:
    """One record per (scene, objects, planner): success rate and the means/medians of PLANNER_METRICS."""
    out = []
    for scene, objects in sorted({(r["scene"], r["objects"]) for r in rows}):
        mine = [r for r in rows if r["scene"] == scene and r["objects"] == objects]
        for planner, agg in aggregate(mine).items():
            rec = {"scene": scene, "objects": objects, "placements": mine[0]["placements"],
                   "density": mine[0]["density"], "planner": planner, "trials": agg["trials"],
                   "solved": agg["solved"], "success_rate": agg["success_rate"]}
            for key, _, stat in PLANNER_METRICS:
                rec[f"{stat}_{key}"] = agg[key][stat]
            out.append(rec)
    return out


def density_summary(rows: list[dict]) -> list[dict]:
    """One record per (scene, objects): density, success, mean motion validations and time, and the
    sLRS/LRS ratios (of the plain "lrs" and "slrs" planners, when both ran)."""
    out = []
    for scene, objects in sorted({(r["scene"], r["objects"]) for r in rows}):
        mine = [r for r in rows if r["scene"] == scene and r["objects"] == objects]
        agg = aggregate(mine)
        if not all(a in agg for a in ALGORITHMS):
            continue
        rat = ratios(agg)
        out.append({"scene": scene, "objects": objects, "placements": mine[0]["placements"],
                    "density": mine[0]["density"], "trials": agg["lrs"]["trials"],
                    **{f"{a}_solved": agg[a]["solved"] for a in ALGORITHMS},
                    **{f"{a}_mean_motion_validations": agg[a]["motion_validations"]["mean"] for a in ALGORITHMS},
                    **{f"{a}_mean_motion_prunes": agg[a]["motion_prunes"]["mean"] for a in ALGORITHMS},
                    **{f"{a}_mean_time_s": agg[a]["total_s"]["mean"] for a in ALGORITHMS},
                    "ratio_motion_validations": rat["motion_validations"],
                    "ratio_action_validations": rat["action_validations"], "ratio_time": rat["time"]})
    return out


def planners_markdown(summary: list[dict]) -> str:
    labels = " | ".join(label for _, label, _ in PLANNER_METRICS)
    lines = ["| Scene | Objects | Density | Planner | Solved | " + labels + " |",
             "|---|---|---|---|---|" + "---|" * len(PLANNER_METRICS)]
    for s in summary:
        cells = [_fmt(s[f"{stat}_{key}"]) for key, _, stat in PLANNER_METRICS]
        lines.append(f"| {s['scene']} | {s['objects']} | {s['density']:.2f} | {s['planner']} | "
                     f"{s['solved']}/{s['trials']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def density_markdown(summary: list[dict], title: str, planners: list[dict] | None = None) -> str:
    lines = [f"# {title}", ""]
    if planners:
        lines += ["Plan lengths over solved trials; the bound is the admissible lower bound of "
                  "slrs.rearrange.taskmodel under the run's reachability constraints.", "",
                  planners_markdown(planners), "## sLRS / LRS", ""]
    lines += ["| Scene | Objects | Density | Solved LRS / sLRS | Mean motion validations LRS / sLRS | "
              "sLRS/LRS validations | sLRS/LRS actions validated | Mean motion prunes LRS / sLRS | "
              "Mean time (s) LRS / sLRS | sLRS/LRS time |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for s in summary:
        lines.append(
            f"| {s['scene']} | {s['objects']} | {s['density']:.2f} | {s['lrs_solved']}/{s['trials']} / "
            f"{s['slrs_solved']}/{s['trials']} | {_fmt(s['lrs_mean_motion_validations'])} / "
            f"{_fmt(s['slrs_mean_motion_validations'])} | {_fmt(s['ratio_motion_validations'])} | "
            f"{_fmt(s['ratio_action_validations'])} | "
            f"{_fmt(s['lrs_mean_motion_prunes'])} / {_fmt(s['slrs_mean_motion_prunes'])} | "
            f"{_fmt(s['lrs_mean_time_s'])} / {_fmt(s['slrs_mean_time_s'])} | {_fmt(s['ratio_time'])} |")
    return "\n".join(lines) + "\n"


def plot_density(summary: list[dict], path: Path, planners: list[dict] | None = None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("success_rate", "Solved (share of trials)"), ("mean_excess_over_bound", "Plan length - lower bound"),
              ("mean_motion_prunes", "Mean motion prunes"), ("mean_total_s", "Mean time (s)")]
    planners = planners or []
    scenes = sorted({s["scene"] for s in planners}) or sorted({s["scene"] for s in summary})
    fig, axes = plt.subplots(len(scenes) + 1, len(panels), figsize=(4.2 * len(panels), 3.4 * (len(scenes) + 1)),
                             squeeze=False)
    for row, scene in enumerate(scenes):
        for ax, (key, label) in zip(axes[row], panels):
            for planner in dict.fromkeys(p["planner"] for p in planners):
                mine = sorted((p for p in planners if p["scene"] == scene and p["planner"] == planner),
                              key=lambda p: p["objects"])
                ax.plot([p["objects"] for p in mine], [p[key] if p[key] is not None else float("nan") for p in mine],
                        "o-", label=planner)
            ax.set_title(f"{scene}: {label}", fontsize=9)
            ax.set_xlabel("objects")
        if axes[row][0].get_legend_handles_labels()[0]:
            axes[row][0].legend(fontsize=8)
    for ax, key, label in zip(axes[-1], ("ratio_motion_validations", "ratio_time"),
                              ("sLRS / LRS mean motion validations", "sLRS / LRS mean time")):
        for scene in sorted({s["scene"] for s in summary}):
            mine = sorted((s for s in summary if s["scene"] == scene), key=lambda s: s["density"])
            ax.plot([s["density"] for s in mine], [s[key] if s[key] is not None else float("nan") for s in mine],
                    "o-", label=scene)
        ax.axhline(1.0, color="#999", lw=0.8, ls="--")
        ax.set_xlabel("objects / graspable placements")
        ax.set_title(label, fontsize=9)
        if ax.get_legend_handles_labels()[0]:  # (the reference line at 1 has no label)
            ax.legend(fontsize=8)
    for ax in axes[-1][2:]:
        ax.axis("off")
    fig.suptitle("Density sweep (below 1 = sLRS better)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_ompl_logs(out: Path, rows: list[dict], budget: dict[str, float], seed: int, total_s: float) -> list[Path]:
    """One OMPL benchmark log per (scene, objects), under out/ompl/."""
    from slrs.bench.ompl_log import write_log

    paths = []
    for scene, objects in sorted({(r["scene"], r["objects"]) for r in rows}):
        mine = [r for r in rows if r["scene"] == scene and r["objects"] == objects]
        path = out / "ompl" / f"{scene}_{objects:02d}.log"
        write_log(path, f"{scene}_{objects:02d}objects", mine, seed=seed, time_limit=budget.get(scene, 0.0),
                  total_s=total_s, setup={"scene": scene, "objects": objects, "placements": mine[0]["placements"],
                                          "reachability": mine[0]["reachability"]})
        paths.append(path)
    return paths


def run_density(args: argparse.Namespace) -> int:
    """`slrs bench density`: every planner for several object counts, on the default and a larger grid."""
    import time

    _require_extras(args, "density")
    planners = tuple(getattr(args, "planners", None) or DEFAULT_PLANNERS)
    scenes = [(args.scene, list(args.objects), args.budget)]
    if args.large_scene:
        large = getattr(args, "large_objects", None) or list(args.objects)
        scenes.append((args.large_scene, list(large), getattr(args, "large_budget", None) or args.budget))
    budgets = {_prepare(scene, args.json): budget for scene, _, budget in scenes}
    tasks = []
    for scene, counts, budget in scenes:
        for n in counts:
            tasks += _tasks(scene, n, args.trials, args.seed, budget, planners, getattr(args, "reachability", None))
    t0 = time.perf_counter()
    rows = run_trials(tasks, args.workers, args.dask_scheduler, args.json)
    total = time.perf_counter() - t0
    summary = density_summary(rows)
    per_planner = planner_summary(rows)
    out = _out_dir(args, "density")
    write_rows(out, "density", rows, {"configs": summary, "planners": per_planner, "trials": args.trials,
                                      "seed": args.seed, "budget_s": args.budget, "budgets_s": budgets,
                                      "wall_s": total})
    logs = write_ompl_logs(out, rows, budgets, args.seed, total)
    md = density_markdown(summary, f"Density sweep: {args.trials} trials per row (seed {args.seed}, budgets "
                                   + ", ".join(f"{k} {v:g} s" for k, v in budgets.items())
                                   + f", reachability {rows[0]['reachability']}; {total / 60:.1f} min)",
                          per_planner)
    (out / "density.md").write_text(md)
    plot_density(summary, out / "density.png", per_planner)
    if args.json:
        print(json.dumps({"configs": summary, "planners": per_planner, "out": str(out), "rows": rows}))
    else:
        print(md)
        print(f"results in {out}/ (density_trials.csv, density_trials.json, density.md, density.png, "
              f"{len(logs)} OMPL logs in ompl/)")
    return 0
