"""`slrs bench suite`: fixed rearrangement instances, so results can be compared across planners and
across implementations (no public shelf-rearrangement benchmark exists).

An instance file (benchmarks/instances/SCENE_NNobjects.json) is one JSON object:

- `format`: "slrs-instances", `version`: 1;
- `scene`: a bundled scene name (or a path relative to the file), `objects`: the object count,
  `placements`: the scene's graspable placements (a consistency check);
- `generator`: how the instances were drawn (`slrs.rearrange.problem.random_problem` with the
  given seed: distinct random starts and distinct random goals, every object moving);
- `instances`: a list of {`id`, `seed`, `start`, `goal`, `objects_to_move`, `lower_bound`},
  with `start`/`goal` one placement name per object, `lower_bound` the admissible
  bound on the plan length (slrs.rearrange.taskmodel) per reachability mode, and
  `provably_impossible` per mode: true if the goal's set of occupied placements cannot be
  reached from the start's under that mode's reachability tables (no planner can solve it;
  slrs.rearrange.staged.occupancy_reachable), false if not proved (solvable or unknown).

`slrs bench suite --generate` (re)writes the files; `slrs bench suite` runs planner settings on
them and writes the same rows, tables and OMPL logs as `slrs bench density`.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from slrs.bench.density import density_markdown, density_summary, planner_summary, plot_density, write_ompl_logs
from slrs.bench.trials import (
    BenchError,
    Trial,
    out_dir,
    parse_planner,
    prepare_scene,
    require_extras,
    run_trials,
    write_rows,
)

FORMAT, VERSION = "slrs-instances", 1
INSTANCES_DIR = Path(__file__).resolve().parents[2] / "benchmarks" / "instances"
SUITE = {"shelf_3x6": (3, 6, 9, 12), "shelf_wide": (8, 12, 16, 20)}  # the densities of the suite
PER_FILE = 20
BUDGETS = {"shelf_3x6": 30.0, "shelf_wide": 120.0}  # per query; LRS's own experiments used 120 s / 240 s
# --generate proves instances impossible by searching at most IMPOSSIBLE_LIMIT occupancies, and only
# where there are at most IMPOSSIBLE_SPACE of them (a roomy shelf's component is huge and always connected)
IMPOSSIBLE_LIMIT, IMPOSSIBLE_SPACE = 2000, 20000


def generate(out: Path = INSTANCES_DIR, per_file: int = PER_FILE) -> list[Path]:
    """Draw the suite's instances from seeds 0..per_file-1 (the density sweep's trial seeds) and write them."""
    from slrs.rearrange.constraints import REACHABILITY_MODES, Reachability
    from slrs.rearrange.problem import random_problem, usable_placements
    from slrs.rearrange.staged import occupancy_reachable
    from slrs.rearrange.taskmodel import TaskModel
    from slrs.workspace import load_workspace

    paths = []
    for scene, counts in SUITE.items():
        ws = load_workspace(scene)
        for n in counts:
            items = []
            for t in range(per_file):
                pr = random_problem(ws, n, t)
                tasks = {m: TaskModel(Reachability(ws.grasps, pr.goal, pr.shapes, mode=m)) for m in REACHABILITY_MODES}
                bounds = {m: t.lower_bound(tuple(pr.start)) for m, t in tasks.items()}
                small = math.comb(len(usable_placements(ws)), n) <= IMPOSSIBLE_SPACE
                impossible = {m: small and occupancy_reachable(t, tuple(pr.start), tuple(pr.goal),
                                                               IMPOSSIBLE_LIMIT) is False for m, t in tasks.items()}
                items.append({"id": f"{scene}-{n:02d}-{t:02d}", "seed": t,
                              "start": pr.placement_names(pr.start), "goal": pr.placement_names(pr.goal),
                              "objects_to_move": sum(a != b for a, b in zip(pr.start, pr.goal)),
                              "lower_bound": bounds, "provably_impossible": impossible})
            doc = {"format": FORMAT, "version": VERSION, "scene": scene, "objects": n,
                   "placements": len(usable_placements(ws)),
                   "generator": "slrs.rearrange.problem.random_problem(workspace, objects, seed)",
                   "instances": items}
            path = Path(out) / f"{scene}_{n:02d}objects.json"
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(doc, indent=1) + "\n")
            paths.append(path)
    return paths


def load_instances(path: Path) -> dict:
    """Read and check one instance file; errors name the file and the field."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise BenchError(f"{path}: cannot read ({e.strerror})") from None
    except json.JSONDecodeError as e:
        raise BenchError(f"{path}: not JSON ({e.msg} at line {e.lineno})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else doc
        raise BenchError(f"{path}: field format: expected {FORMAT!r}, got {got!r}")
    if doc.get("version") != VERSION:
        raise BenchError(f"{path}: field version: expected {VERSION}, got {doc.get('version')!r}")
    for field, kind in (("scene", str), ("objects", int), ("instances", list)):
        if not isinstance(doc.get(field), kind):
            raise BenchError(f"{path}: field {field}: expected a {kind.__name__}, got {doc.get(field)!r}")
    for i, inst in enumerate(doc["instances"]):
        for field in ("start", "goal"):
            v = inst.get(field) if isinstance(inst, dict) else None
            if not (isinstance(v, list) and len(v) == doc["objects"] and all(isinstance(x, str) for x in v)):
                raise BenchError(f"{path}: field instances[{i}].{field}: expected {doc['objects']} placement "
                                 f"names, got {v!r}")
        inst.setdefault("id", f"{doc['scene']}-{i}")
        inst.setdefault("seed", i)
    if (path.parent / doc["scene"]).is_file():  # a scene file beside the instances (else a bundled name)
        doc["scene"] = str(path.parent / doc["scene"])
    return doc


def _files(args: argparse.Namespace) -> list[Path]:
    given = [Path(p) for p in (args.instances or [INSTANCES_DIR])]
    files: list[Path] = []
    for p in given:
        if p.is_dir():
            files += sorted(p.glob("*.json"))
        elif p.exists():
            files.append(p)
        else:
            raise BenchError(f"{p}: no such instance file or folder")
    if not files:
        raise BenchError(f"no instance files in {', '.join(map(str, given))} (make them with --generate)")
    return files


def run(args: argparse.Namespace) -> int:
    """`slrs bench suite`: run planner settings on the committed instances (or write them with --generate)."""
    import time

    require_extras(args, "suite")
    if args.generate:
        for p in generate(Path(args.instances[0]) if args.instances else INSTANCES_DIR):
            print(p)
        return 0
    if getattr(args, "task_only", False):
        return run_task_only(args)
    if getattr(args, "optimal", 0):
        raise BenchError(f"--optimal {args.optimal}: only with --task-only (the solver's own shortening pass "
                         f"already seeks the optimum; see Stats.task_optimum)")
    planners = tuple(args.planners)
    for p in planners:
        parse_planner(p)
    tasks = []
    impossible: list[str] = []  # instances no planner can solve under the run's reachability tables
    budgets: dict[str, float] = {}
    for f in _files(args):
        doc = load_instances(f)
        name = prepare_scene(doc["scene"], args.json)
        budget = args.budget or BUDGETS.get(name, 30.0)
        budgets[name] = budget
        chosen = doc["instances"][: args.limit] if args.limit else doc["instances"]
        mode = args.reachability or "approach"
        impossible += [str(inst["id"]) for inst in chosen if (inst.get("provably_impossible") or {}).get(mode)]
        for k, inst in enumerate(chosen):
            tasks.append(Trial(doc["scene"], doc["objects"], k, int(inst["seed"]), budget, planners,
                               args.reachability, tuple(inst["start"]), tuple(inst["goal"]), str(inst["id"])))
    t0 = time.perf_counter()
    rows = run_trials(tasks, args.workers, args.dask_scheduler, args.json)
    total = time.perf_counter() - t0
    summary, per_planner = density_summary(rows), planner_summary(rows)
    out = out_dir(args, "suite")
    write_rows(out, "suite", rows, {"configs": summary, "planners": per_planner, "budgets_s": budgets,
                                    "wall_s": total, "provably_impossible": impossible})
    logs = write_ompl_logs(out, rows, budgets, 0, total)
    md = density_markdown(summary, f"Benchmark suite: {len(tasks)} instances ({', '.join(planners)}; reachability "
                                   f"{rows[0]['reachability']}; {total / 60:.1f} min)", per_planner)
    if impossible:
        md += (f"\n{len(impossible)} of the {len(tasks)} instances are provably impossible under these reachability "
               f"tables (the goal's occupied placements cannot be reached from the start's): {', '.join(impossible)}\n")
    (out / "suite.md").write_text(md)
    plot_density(summary, out / "suite.png", per_planner)
    if args.json:
        print(json.dumps({"planners": per_planner, "configs": summary, "out": str(out), "rows": rows,
                          "provably_impossible": impossible}))
    else:
        print(md)
        print(f"results in {out}/ (suite_trials.csv, suite_trials.json, suite.md, suite.png, "
              f"{len(logs)} OMPL logs in ompl/)")
    return 0


def task_only(doc: dict, mode: str, limit: int | None = None, optimal: int = 0) -> list[dict]:
    """The staged strategy's task planner alone on one instance file (no motions, no time budget): per
    instance, whether it found a plan (checked move by move) or proved the instance impossible, its length,
    the bound and the seconds it took (slrs.rearrange.direct.DirectPlanner.solve: the straight-to-goal
    planner's best plan, else the goal-by-goal planner's), and the goal-by-goal planner's plan alone
    (`goal_by_goal_length`, `goal_by_goal_seconds`: slrs.rearrange.staged.StagedPlanner). With `optimal`
    expansions, also the shortest plan under the same tables (staged.optimum): `optimum` (None unless
    proven), `optimum_bound` (what no plan can beat) and its seconds."""
    import time

    from slrs.rearrange.constraints import Reachability
    from slrs.rearrange.direct import DirectPlanner
    from slrs.rearrange.problem import problem_from_names
    from slrs.rearrange.staged import StagedPlanner, occupancy_reachable, optimum, possible
    from slrs.rearrange.taskmodel import TaskModel
    from slrs.workspace import load_workspace

    ws = load_workspace(doc["scene"])
    rows = []
    for inst in doc["instances"][:limit] if limit else doc["instances"]:
        pr = problem_from_names(ws, inst["start"], inst["goal"])
        task = TaskModel(Reachability(ws.grasps, pr.goal, pr.shapes, mode=mode))
        start, planner, staged = tuple(pr.start), DirectPlanner(task), StagedPlanner(task)
        t0 = time.perf_counter()
        moves = planner.solve(start)
        seconds = time.perf_counter() - t0
        t0 = time.perf_counter()
        alone = staged.plan(start)
        staged_s = time.perf_counter() - t0
        for what, plan in (("staged", moves), ("goal-by-goal", alone)):
            if plan is not None and not possible(task, start, plan):
                raise BenchError(f"{inst['id']}: the {what} plan is not possible under the tables (a planner bug)")
        impossible = moves is None and occupancy_reachable(task, start, tuple(pr.goal)) is False
        row = {"id": str(inst["id"]), "scene": ws.scene.name, "objects": doc["objects"], "reachability": mode,
               "solved": moves is not None, "impossible": impossible,
               "plan_length": None if moves is None else len(moves),
               "lower_bound": task.lower_bound(start), "seconds": seconds, "expansions": planner.expansions,
               "plans": planner.plans, "goal_by_goal_length": None if alone is None else len(alone),
               "goal_by_goal_seconds": staged_s}
        if optimal and not impossible:
            t0 = time.perf_counter()
            opt = optimum(task, start, optimal)
            if opt.moves is not None and not possible(task, start, opt.moves):
                raise BenchError(f"{inst['id']}: the optimal plan is not possible under the tables (a planner bug)")
            row |= {"optimum": None if opt.moves is None else len(opt.moves), "optimum_bound": opt.bound,
                    "optimum_seconds": time.perf_counter() - t0, "optimum_expansions": opt.expansions}
        rows.append(row)
    return rows


def _mean(xs: list) -> float:
    return sum(xs) / len(xs) if xs else float("nan")


def task_markdown(rows: list[dict]) -> str:
    optimal = any("optimum_bound" in r for r in rows)
    head = ("| Scene | Objects | Reachability | Solved | Proved impossible | Plan length (mean) | Bound (mean) | "
            "Seconds (mean) | Seconds (max) | Goal-by-goal alone: solved, plan length (mean, same instances) |")
    rule = "|---|---|---|---|---|---|---|---|---|---|"
    if optimal:
        head += " Optimum proven | Optimum (mean, proven) | Bound (mean, same instances) | Optimum seconds (max) |"
        rule += "---|---|---|---|"
    out = [head, rule]
    for key in dict.fromkeys((r["scene"], r["objects"], r["reachability"]) for r in rows):
        mine = [r for r in rows if (r["scene"], r["objects"], r["reachability"]) == key]
        ok = [r for r in mine if r["solved"]]
        line = (f"| {key[0]} | {key[1]} | {key[2]} | {len(ok)}/{len(mine)} | {sum(r['impossible'] for r in mine)} | "
                f"{_mean([r['plan_length'] for r in ok]):.1f} | {_mean([r['lower_bound'] for r in ok]):.1f} | "
                f"{_mean([r['seconds'] for r in mine]):.2f} | {max(r['seconds'] for r in mine):.2f} | "
                f"{sum(r.get('goal_by_goal_length') is not None for r in mine)}/{len(mine)}, "
                f"{_mean([r['goal_by_goal_length'] for r in ok if r.get('goal_by_goal_length') is not None]):.1f} |")
        if optimal:
            tried = [r for r in mine if "optimum_bound" in r]
            proven = [r for r in tried if r["optimum"] is not None]
            secs = [r["optimum_seconds"] for r in tried]
            line += (f" {len(proven)}/{len(tried)} | {_mean([r['optimum'] for r in proven]):.2f} | "
                     f"{_mean([r['lower_bound'] for r in proven]):.2f} | {max(secs) if secs else float('nan'):.2f} |")
        out.append(line)
    return "\n".join(out) + "\n"


def run_task_only(args: argparse.Namespace) -> int:
    """`slrs bench suite --task-only`: the task planner alone on the instance files."""
    from tqdm import tqdm

    mode = args.reachability or "approach"
    rows: list[dict] = []
    for f in tqdm(_files(args), desc="instance files", disable=args.json):
        rows += task_only(load_instances(f), mode, args.limit, getattr(args, "optimal", 0))
    md = "# Staged task planner alone (no motions)\n\n" + task_markdown(rows)
    out = out_dir(args, "suite")
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "task_only.json").write_text(json.dumps(rows, indent=1))
        (out / "task_only.md").write_text(md)
    except OSError as e:
        raise BenchError(f"{out}: cannot write results ({e.strerror})") from None
    print(json.dumps({"rows": rows, "out": str(out)}) if args.json
          else md + f"\nresults in {out}/ (task_only.json, task_only.md)")
    return 0
