"""`slrs bench ...`: the benchmarks, each a module of slrs.bench run only when its command runs."""

from __future__ import annotations

import argparse

from slrs.cli.args import REACHABILITY_CHOICES, SEED, acceleration, count, lazy, seconds
from slrs.rearrange.registry import DEFAULT_PLANNERS, STRATEGIES


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks that print ratios against baselines run alongside")
    bsub = p.add_subparsers(dest="bench", required=True)
    b = bsub.add_parser("fk", help="batched FK vs yourdfpy, and edge-checking throughput")
    b.add_argument("scene", nargs="?", default=None)
    b.add_argument("--configs", type=count(1, 10_000_000), default=10_000)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=lazy("slrs.bench.fk:run"))
    b = bsub.add_parser("spite", help="SPITE updates vs exact re-validation and a DRM voxel map")
    b.add_argument("scene", nargs="?", default=None)
    b.add_argument("--moves", type=count(1, 1_000_000), default=200, help="random object moves to time")
    b.add_argument("--scaling", action=argparse.BooleanOptionalAction, default=True,
                   help="also time roadmaps of ~1k, 10k and 100k edges")
    b.add_argument("--tradeoff", action=argparse.BooleanOptionalAction, default=True,
                   help="also measure false unknowns vs update time vs memory at 1, 2 and 4 volume samples per step")
    b.add_argument("--out", default=None, help="folder for spite.json and the trade-off plot spite_tradeoff.png")
    b.add_argument("--seed", type=SEED, default=0)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=lazy("slrs.bench.spite:run"))
    for name, help_ in (("table1", "the paper's Table I: LRS vs sLRS on random 3-object trials"),
                        ("density", "sLRS/LRS ratios as the number of objects grows")):
        b = bsub.add_parser(name, help=help_)
        b.add_argument("scene", nargs="?", default=None)
        b.add_argument("--trials", type=count(1, 100_000), default=50)
        b.add_argument("--seed", type=SEED, default=0)
        b.add_argument("--workers", type=count(1, 1024), default=None, help="parallel processes (default: CPU count)")
        b.add_argument("--dask-scheduler", default=None, help="send trials to this Dask scheduler address")
        b.add_argument("--budget", type=seconds, default=30.0, help="time budget per query (s)")
        b.add_argument("--out", default=None, help="folder for CSV, JSON, Markdown and PNG results")
        b.add_argument("--json", action="store_true")
        b.add_argument("--reachability", choices=list(REACHABILITY_CHOICES), default=None,
                       help="reachability constraints (default: the scene's, 'approach' in the bundled scenes)")
        if name == "table1":
            b.add_argument("--strategy", choices=list(STRATEGIES), default="random",
                           help="perturbation strategy of both algorithms (default LRS's random perturbations)")
            b.add_argument("--seeds", type=SEED, nargs="+", default=None, metavar="SEED",
                           help="one set of --trials trials per seed, each the set --seed SEED runs; reports "
                                "every set's means and their mean and spread across sets (instead of --seed)")
            b.add_argument("--max-expansions", type=count(1, 1_000_000_000), default=None, metavar="N",
                           help="also bound each query's search by N expansions (a count, the same on any machine)")
            b.add_argument("--postprocess", action="store_true",
                           help="also shortcut and smooth the plans' motions (off by default: Table I measures the "
                                "search; the pass's cost goes to the postprocess_* columns, not the times)")
        if name == "density":
            b.add_argument("--objects", type=count(1, 64), nargs="+", default=[3, 6, 9, 12])
            b.add_argument("--large-scene", default="shelf_wide")
            b.add_argument("--large-objects", type=count(1, 64), nargs="+", default=[8, 12, 16, 20],
                           help="object counts on the large scene (default 8 12 16 20)")
            b.add_argument("--large-budget", type=seconds, default=120.0,
                           help="time budget per query on the large scene (s)")
            b.add_argument("--planners", nargs="+", default=None,
                           help=f"ALGORITHM[+STRATEGY] settings (default: {' '.join(DEFAULT_PLANNERS)})")
        b.set_defaults(func=lazy(f"slrs.bench.{name}:run_{name}"))
    b = bsub.add_parser("motions", help="raw vs shortcut vs smoothed motions of the same plans, and OMPL's simplifier")
    b.add_argument("scene", nargs="?", default=None)
    b.add_argument("--plans", type=count(1, 100_000), default=50)
    b.add_argument("--seed", type=SEED, default=0, help="problem i is drawn with seed SEED + i")
    b.add_argument("--objects", type=count(1, 64), default=None, help="objects per problem (default the scene's)")
    b.add_argument("--budget", type=seconds, default=60.0, help="time budget per query (s)")
    b.add_argument("--max-acceleration", type=acceleration, default=None, metavar="RAD_S2",
                   help="cap every joint's acceleration for the timing, replacing the scene's "
                        "robot.max_acceleration (default 5 rad/s^2)")
    b.add_argument("--ompl", action=argparse.BooleanOptionalAction, default=True,
                   help="also simplify the same motions with OMPL's PathSimplifier (pip install ompl)")
    b.add_argument("--out", default=None, help="write the rows and the summary (JSON) here")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=lazy("slrs.bench.motions:run"))
    b = bsub.add_parser("suite", help="planner settings on the committed benchmark instances (benchmarks/instances)")
    b.add_argument("instances", nargs="*", help="instance files or folders (default benchmarks/instances)")
    b.add_argument("--planners", nargs="+", default=list(DEFAULT_PLANNERS),
                   help="ALGORITHM[+STRATEGY] settings")
    b.add_argument("--reachability", choices=list(REACHABILITY_CHOICES), default=None)
    b.add_argument("--budget", type=seconds, default=None,
                   help="time budget per query (default 30 s on shelf_3x6, 120 s on shelf_wide)")
    b.add_argument("--limit", type=count(1, 1_000_000), default=None, help="only the first N instances of each file")
    b.add_argument("--workers", type=count(1, 1024), default=None, help="parallel processes (default: CPU count)")
    b.add_argument("--dask-scheduler", default=None)
    b.add_argument("--out", default=None, help="folder for the results (default benchmarks/results/suite)")
    b.add_argument("--generate", action="store_true", help="(re)write the instance files instead of running")
    b.add_argument("--task-only", action="store_true",
                   help="only the staged strategy's task planner under the reachability tables (no motions): per "
                        "instance solved or proved impossible, plan length, bound, seconds; the goal-by-goal planner "
                        "alone beside it")
    b.add_argument("--optimal", type=count(0, 100_000_000), default=0, metavar="EXPANSIONS",
                   help="with --task-only: also the shortest plan under the tables (A*, at most EXPANSIONS "
                        "expansions per instance; a bound it proved when it stops early)")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=lazy("slrs.bench.suite:run"))
