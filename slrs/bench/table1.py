"""`slrs bench table1`: the paper's experiment (Sec. III, Table I), LRS against sLRS.

Each trial draws a random problem (distinct random starts and goals among the
graspable placements) and runs LRS and then sLRS on it in the same process, so
both see the same problem and the same machine load (slrs.bench.trials runs them, in parallel
processes or on an existing Dask cluster). Results: per-trial rows (CSV and
JSON), the table (Markdown) and a plot (PNG) in the output folder. `run_density` (slrs.bench.density)
is exported here too, where scripts found it before.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slrs.bench.density import run_density
from slrs.bench.trials import (
    EXTRA_METRICS,
    METRICS,
    BenchError,
    Trial,
    aggregate,
    fmt,
    out_dir,
    prepare_scene,
    ratios,
    require_extras,
    run_trials,
    trial_seed,
    trial_tasks,
    write_rows,
)
from slrs.rearrange.registry import ALGORITHMS

__all__ = ["BenchError", "Trial", "aggregate", "paper_markdown", "run_density", "run_table1", "table1_markdown",
           "trial_seed"]

if TYPE_CHECKING:  # the planner loads in the worker processes that run trials, not when the CLI starts
    pass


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


def _fmt_spread(d: dict[str, float | None]) -> str:
    """"2.31 ± 0.40 (1.80-2.90)" over several sets, "2.31" over one."""
    if d.get("mean") is None:
        return "-"
    if d.get("std") is None:
        return fmt(d["mean"])
    return f"{d['mean']:.2f} ± {d['std']:.2f} ({d['min']:.2f}-{d['max']:.2f})"


def seed_sets_markdown(sets: list[dict], across: dict[str, Any]) -> str:
    """Each seed set's means (motion prunes, actions validated, solved, time) and their spread across sets."""
    lines = ["| Seed set | Trials | LRS motion prunes | sLRS motion prunes | LRS actions validated | "
             "sLRS actions validated | sLRS/LRS actions | LRS solved | sLRS solved | LRS time (s) | sLRS time (s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]

    def mean(agg: dict, alg: str, key: str) -> str:
        return fmt(agg[alg][key]["mean"]) if alg in agg else "-"

    for s in sets:
        a = s["aggregates"]
        solved = [f"{a[x]['solved']}/{a[x]['trials']}" if x in a else "-" for x in ALGORITHMS]
        lines.append(f"| {s['seed']} | {s['trials']} | {mean(a, 'lrs', 'motion_prunes')} | "
                     f"{mean(a, 'slrs', 'motion_prunes')} | {mean(a, 'lrs', 'action_validations')} | "
                     f"{mean(a, 'slrs', 'action_validations')} | "
                     f"{fmt(s['ratios_slrs_over_lrs']['action_validations'])} | {solved[0]} | {solved[1]} | "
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
            paper = [fmt(pl), fmt(ps), fmt(ps / pl if pl else None)]
        elif key == "action_validations":
            paper = ["-", "-", f"{PAPER_VALIDATION_RATIO:.2f} (text: 15% fewer)"]
        else:
            paper = ["-", "-", "-"]
        mine = [fmt(means[a][key]["mean"]) if a in means else "-" for a in ALGORITHMS]
        if key in ours_ratio:
            r = ours_ratio[key]
        else:
            a, b = (means[x][key]["mean"] if x in means else None for x in ALGORITHMS)
            r = b / a if a and b is not None else None
        lines.append(f"| {label} | " + " | ".join(paper + mine + [fmt(r)]) + " |")
    return "\n".join(lines) + "\n"


def table1_markdown(agg: dict[str, dict], title: str, sets: list[dict] | None = None,
                    across: dict[str, Any] | None = None) -> str:
    """Table I over all trials; with several seed sets, each set's means and their spread; the paper beside ours."""
    lines = [f"# {title}", "", "| Metric | LRS median | LRS mean | sLRS median | sLRS mean |", "|---|---|---|---|---|"]
    for key, label in METRICS:
        cells = [fmt(agg.get(a, {}).get(key, {}).get(s)) for a in ALGORITHMS for s in ("median", "mean")]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("| Success rate | " + " | ".join(
        f"{agg[a]['solved']}/{agg[a]['trials']}" if a in agg else "-" for a in ALGORITHMS for _ in (0, 1)) + " |")
    rat = ratios(agg)
    lines += ["", f"sLRS / LRS: mean motion validations {fmt(rat['motion_validations'])} (edge checks), "
                  f"{fmt(rat['action_validations'])} (actions), mean motion prunes {fmt(rat['motion_prunes'])}, "
                  f"mean time {fmt(rat['time'])}."]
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
            lines.append(f"| {label} | {fmt(PAPER_TABLE1[key][0])} | {fmt(PAPER_TABLE1[key][2])} |")
    return "\n".join(lines) + "\n"


def plot_table1(rows: list[dict], path: Path) -> None:
    """A PNG of LRS against sLRS: one box plot per metric over the trials, and the share solved."""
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


def run_table1(args: argparse.Namespace) -> int:
    """`slrs bench table1`: LRS and sLRS on the same random 3-object trials; the paper's Table I.

    With `--seeds S1 S2 ...` it runs one set of `--trials` trials per seed (each set the trials `--seed S`
    runs) and reports every set's means and their spread across sets, besides the table over all trials.
    """
    require_extras(args, "table1")
    scene = args.scene
    seeds = list(getattr(args, "seeds", None) or [args.seed])
    if len(set(seeds)) != len(seeds):
        raise BenchError(f"--seeds: each seed set once, got {' '.join(map(str, seeds))}")
    prepare_scene(scene, args.json)
    strategy = getattr(args, "strategy", "random")
    planners = tuple(a if strategy == "random" else f"{a}+{strategy}" for a in ALGORITHMS)
    reach = getattr(args, "reachability", None)
    limit = getattr(args, "max_expansions", None)
    post = bool(getattr(args, "postprocess", False))
    tasks = [t for s in seeds for t in trial_tasks(scene, 3, args.trials, s, args.budget, planners, reach, limit, post)]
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
    out = out_dir(args, "table1")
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

