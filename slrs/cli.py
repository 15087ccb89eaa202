"""The `slrs` command: build, plan, bench, and (through a plugin) app.

Every subcommand turns library errors (bad scene files, unconnectable roadmaps,
bad problems) into one clear line on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable
from importlib import import_module
from importlib.metadata import entry_points
from typing import NoReturn

from slrs.core.progress import TqdmProgress
from slrs.rearrange.registry import ALGORITHMS, DEFAULT_PLANNERS, STRATEGIES, strategy_help

REACHABILITY_CHOICES = ("approach", "grasp")  # slrs.rearrange.constraints.REACHABILITY_MODES


def _lazy(target: str) -> Callable[[argparse.Namespace], int]:
    """`module:function`, imported only when the subcommand runs (keeps `slrs --help` fast)."""
    mod, _, fn = target.partition(":")
    return lambda args: getattr(import_module(mod), fn)(args)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (`slrs plan: error: argument --budget: ...`), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message.splitlines()[0] if message else ''}\n")


def count(lo: int, hi: int) -> Callable[[str], int]:
    """argparse type: an integer in lo..hi (counts, seeds, worker numbers)."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not an integer: {text[:40]!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"must be {lo}..{hi}, not {v}")
        return v
    return parse


def seconds(text: str) -> float:
    """argparse type: a finite, positive time budget in seconds (`nan` used to remove the limit)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None
    if not math.isfinite(v) or v <= 0 or v > 1e6:
        raise argparse.ArgumentTypeError(f"must be a finite number of seconds in (0, 1e6], not {text[:40]!r}")
    return v


SEED = count(0, 2**32 - 1)


def cmd_build(args: argparse.Namespace) -> int:
    from slrs.workspace import load_workspace

    progress = TqdmProgress(disable=args.json)
    ws = load_workspace(args.scene, progress=progress, use_cache=not args.rebuild)
    s = ws.summary()
    if args.json:
        print(json.dumps(s))
    else:
        state = "loaded from cache" if s["cached"] else "built"
        print(f"scene {s['scene']}: roadmap {state} in {s['load_s']:.2f} s")
        print(f"  nodes {s['nodes']}, edges {s['edges']}, grasps {s['grasps']} "
              f"on {s['placements_grasped']}/{s['placements']} placements, connected: {s['connected']}")
        g, sc = ws.grasps, ws.scene
        for k, name in enumerate(sc.shape_names):
            kind = "" if len(sc.shapes) == 1 else f" of shape {name} ({sc.shapes[k].describe()})"
            missing = sorted(set(sc.placement_names()) - {sc.placements[p].name for p in g.placement[g.shape == k]})
            if missing:
                print(f"  warning: no collision-free side grasp for objects{kind} on {', '.join(missing)}; "
                      "they cannot stand there in problems", file=sys.stderr)
    return 0


def _add_build(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("build", help="build (or load) the grasps and PRM roadmap of a scene")
    p.add_argument("scene", nargs="?", default=None, help="scene file or bundled scene name (default shelf_3x6)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--rebuild", action="store_true", help="ignore the cache")
    p.set_defaults(func=cmd_build)


def _speed(text: str) -> float:
    """argparse type: a finite joint speed in rad/s, > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None
    if not (0 < v <= 100):  # also refuses nan
        raise argparse.ArgumentTypeError(f"must be a speed in (0, 100] rad/s, not {text[:40]!r}")
    return v


def _add_plan(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plan", help="solve one rearrangement problem with LRS or sLRS")
    p.add_argument("scene", nargs="?", default=None)
    p.add_argument("--seed", type=SEED, default=None, help="draw a random problem with this seed")
    p.add_argument("--objects", type=count(1, 64), default=None, help="number of objects for a random problem")
    p.add_argument("--start", nargs="+", default=None, help="start placements, one per object (e.g. r0c1 r1c3)")
    p.add_argument("--goal", nargs="+", default=None, help="goal placements, one per object")
    p.add_argument("--algorithm", choices=list(ALGORITHMS), default="slrs")
    p.add_argument("--strategy", choices=list(STRATEGIES), default="random",
                   help=f"how objects get out of each other's way ({strategy_help()})")
    p.add_argument("--reachability", choices=list(REACHABILITY_CHOICES), default=None,
                   help="reachability constraints: the whole approach (default of the scene files) or the "
                        "grasp configuration only (the paper's)")
    p.add_argument("--budget", type=seconds, default=60.0, help="time budget in seconds")
    p.add_argument("--out", default=None, help="write the plan file (JSON) here")
    p.add_argument("--trajectory", default=None,
                   help="write the plan as a JointTrajectory-shaped JSON file (joint_names, points) here")
    p.add_argument("--joint-speed", type=_speed, default=0.5,
                   help="fastest joint speed (rad/s) that times the --trajectory points (default 0.5)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_lazy("slrs.rearrange.plan_file:cmd_plan"))


def _add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="benchmarks that print ratios against baselines run alongside")
    bsub = p.add_subparsers(dest="bench", required=True)
    b = bsub.add_parser("fk", help="batched FK vs yourdfpy, and edge-checking throughput")
    b.add_argument("scene", nargs="?", default=None)
    b.add_argument("--configs", type=count(1, 10_000_000), default=10_000)
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=_lazy("slrs.bench.fk:run"))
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
    b.set_defaults(func=_lazy("slrs.bench.spite:run"))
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
        if name == "density":
            b.add_argument("--objects", type=count(1, 64), nargs="+", default=[3, 6, 9, 12])
            b.add_argument("--large-scene", default="shelf_wide")
            b.add_argument("--large-objects", type=count(1, 64), nargs="+", default=[8, 12, 16, 20],
                           help="object counts on the large scene (default 8 12 16 20)")
            b.add_argument("--large-budget", type=seconds, default=120.0,
                           help="time budget per query on the large scene (s)")
            b.add_argument("--planners", nargs="+", default=None,
                           help=f"ALGORITHM[+STRATEGY] settings (default: {' '.join(DEFAULT_PLANNERS)})")
        b.set_defaults(func=_lazy(f"slrs.bench.table1:run_{name}"))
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
                   help="only the staged task planner under the reachability tables (no motions): per instance "
                        "solved or proved impossible, plan length, bound, seconds")
    b.add_argument("--optimal", type=count(0, 100_000_000), default=0, metavar="EXPANSIONS",
                   help="with --task-only: also the shortest plan under the tables (A*, at most EXPANSIONS "
                        "expansions per instance; a bound it proved when it stops early)")
    b.add_argument("--json", action="store_true")
    b.set_defaults(func=_lazy("slrs.bench.suite:run"))


def cmd_cache(args: argparse.Namespace) -> int:
    """`slrs cache list` and `slrs cache clear [--older-than DAYS]`."""
    from slrs.core import cache

    if args.action == "clear":
        files = cache.clear(args.older_than)
    else:
        files = cache.entries()
    total = sum(e.bytes for e in files)
    if args.json:
        print(json.dumps({"dir": str(cache.cache_dir()), "action": args.action, "files": len(files), "bytes": total,
                          "max_bytes": cache.max_bytes(),
                          "entries": [{"file": e.path.name, "name": e.name, "bytes": e.bytes,
                                       "age_days": round(e.age_days, 3)} for e in files]}))
        return 0
    if args.action == "clear":
        print(f"removed {len(files)} files, {total / 1e6:,.1f} MB from {cache.cache_dir()}")
        return 0
    cap = cache.max_bytes()
    limit = f"cap {cap / 1e9:g} GB, SLRS_CACHE_MAX_GB" if cap else "no cap"
    print(f"{cache.cache_dir()}: {len(files)} files, {total / 1e6:,.1f} MB ({limit})")
    for e in sorted(files, key=lambda e: -e.used):
        print(f"  {e.bytes / 1e6:10,.1f} MB  {e.age_days:7.1f} days  {e.name:12s} {e.path.name}")
    return 0


def _add_cache(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("cache", help="list or clear the cache of built roadmaps, swept volumes and voxel maps")
    csub = p.add_subparsers(dest="action", required=True)
    c = csub.add_parser("list", help="cache files, most recently used first")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_cache)
    c = csub.add_parser("clear", help="delete cache files (all, or those unused for more than --older-than days)")
    c.add_argument("--older-than", type=_days, default=None, metavar="DAYS",
                   help="only files last used more than DAYS days ago")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=cmd_cache)


def _days(text: str) -> float:
    try:
        d = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of days, got {text!r}") from None
    if not d >= 0 or d == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a finite number of days >= 0, got {text!r}")
    return d


def _add_plugins(sub: argparse._SubParsersAction) -> None:
    """Subcommands registered by other installed packages (the workbench registers `app`)."""
    for ep in entry_points(group="slrs.commands"):
        try:
            register = ep.load()
        except ImportError as e:  # a broken plugin must not break the library's own commands
            print(f"slrs: plugin {ep.name!r} could not be loaded: {e}", file=sys.stderr)
            continue
        register(sub)


def parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="slrs", description="Semi-lazy rearrangement planning on a shelf.")
    sub = ap.add_subparsers(dest="command", required=True)
    _add_build(sub)
    _add_plan(sub)
    _add_bench(sub)
    _add_cache(sub)
    _add_plugins(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    from slrs.core.errors import USER_ERRORS

    try:
        args = parser().parse_args(argv)
    except SystemExit as e:  # usage errors and --help: the status argparse chose, also when called in-process
        return e.code if isinstance(e.code, int) else 2
    try:
        return int(args.func(args) or 0)
    except USER_ERRORS as e:
        print(f"slrs: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("slrs: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
