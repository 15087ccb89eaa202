"""`slrs bench density`: every planner for several object counts, on the default and a larger grid.

One row per (scene, objects, planner) with the success rate and the means and medians of the planner metrics
(plan length against the objects to move, the lower bound and a proven optimum; motion prunes; validations;
perturbations), the sLRS / LRS ratios per object count, a plot, and an OMPL benchmark log per configuration.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from slrs.bench.trials import (
    aggregate,
    fmt,
    out_dir,
    prepare_scene,
    ratios,
    require_extras,
    run_trials,
    trial_tasks,
    write_rows,
)
from slrs.rearrange.registry import ALGORITHMS, DEFAULT_PLANNERS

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
    """The per-planner table (planner_summary's records) as Markdown."""
    labels = " | ".join(label for _, label, _ in PLANNER_METRICS)
    lines = ["| Scene | Objects | Density | Planner | Solved | " + labels + " |",
             "|---|---|---|---|---|" + "---|" * len(PLANNER_METRICS)]
    for s in summary:
        cells = [fmt(s[f"{stat}_{key}"]) for key, _, stat in PLANNER_METRICS]
        lines.append(f"| {s['scene']} | {s['objects']} | {s['density']:.2f} | {s['planner']} | "
                     f"{s['solved']}/{s['trials']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def density_markdown(summary: list[dict], title: str, planners: list[dict] | None = None) -> str:
    """The density sweep's report: the per-planner table, then sLRS against LRS per object count."""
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
            f"{s['slrs_solved']}/{s['trials']} | {fmt(s['lrs_mean_motion_validations'])} / "
            f"{fmt(s['slrs_mean_motion_validations'])} | {fmt(s['ratio_motion_validations'])} | "
            f"{fmt(s['ratio_action_validations'])} | "
            f"{fmt(s['lrs_mean_motion_prunes'])} / {fmt(s['slrs_mean_motion_prunes'])} | "
            f"{fmt(s['lrs_mean_time_s'])} / {fmt(s['slrs_mean_time_s'])} | {fmt(s['ratio_time'])} |")
    return "\n".join(lines) + "\n"


def plot_density(summary: list[dict], path: Path, planners: list[dict] | None = None) -> None:
    """A PNG: per scene, success, plan length over the bound, prunes and time against the object count, and
    the sLRS / LRS ratios against density."""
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

    require_extras(args, "density")
    planners = tuple(getattr(args, "planners", None) or DEFAULT_PLANNERS)
    scenes = [(args.scene, list(args.objects), args.budget)]
    if args.large_scene:
        large = getattr(args, "large_objects", None) or list(args.objects)
        scenes.append((args.large_scene, list(large), getattr(args, "large_budget", None) or args.budget))
    budgets = {prepare_scene(scene, args.json): budget for scene, _, budget in scenes}
    tasks = []
    reach = getattr(args, "reachability", None)
    for scene, counts, budget in scenes:
        for n in counts:
            tasks += trial_tasks(scene, n, args.trials, args.seed, budget, planners, reach)
    t0 = time.perf_counter()
    rows = run_trials(tasks, args.workers, args.dask_scheduler, args.json)
    total = time.perf_counter() - t0
    summary = density_summary(rows)
    per_planner = planner_summary(rows)
    out = out_dir(args, "density")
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

