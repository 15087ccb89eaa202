"""Do the defaults solve? `slrs plan SCENE --seed N` on every bundled scene, N = 0 .. 59, in one process.

    nice -n 10 python benchmarks/defaults.py [--scenes shelf_3x6 ...] [--seeds 60] [--strategy NAME] [--out runs.jsonl]

Each problem is what `slrs plan SCENE --seed N` draws (the scene's own object count) and is solved as that
command solves it, with its defaults (sLRS, budget 60 s, the default strategy unless --strategy says another),
then replayed by `check_plan` from its plan file's contents. The workspace and SPITE of a scene are loaded once,
so the times are the solver's. Prints one line per scene (solved, median and worst time) and, with --out, one
JSON line per problem.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from slrs.model.plan_format import parse_plan  # noqa: E402
from slrs.model.scene import bundled_scene_names  # noqa: E402
from slrs.rearrange.events import Solved  # noqa: E402
from slrs.rearrange.plan_file import plan_to_dict  # noqa: E402
from slrs.rearrange.problem import random_problem  # noqa: E402
from slrs.rearrange.solver import Solver  # noqa: E402
from slrs.spite.labels import Spite  # noqa: E402
from slrs.validity.plan_check import check_plan  # noqa: E402
from slrs.workspace import load_workspace  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=bundled_scene_names())
    ap.add_argument("--seeds", type=int, default=60)
    ap.add_argument("--strategy", default=None, help="a strategy instead of the solver's default")
    ap.add_argument("--budget", type=float, default=60.0, help="seconds per problem (slrs plan's default: 60)")
    ap.add_argument("--out", default=None, help="append one JSON line per problem here")
    args = ap.parse_args()
    out = open(args.out, "a") if args.out else None
    worst_rate = 1.0
    for scene in args.scenes:
        ws = load_workspace(scene)
        spite = Spite.build(ws)
        n = len(ws.scene.object_names) or 3
        solved, times = 0, []
        for seed in range(args.seeds):
            problem = random_problem(ws, n, seed)
            kw = {} if args.strategy is None else {"strategy": args.strategy}
            t0 = time.perf_counter()
            end = Solver(ws, problem, "slrs", args.budget, seed=seed, spite=spite, **kw).run()
            ok = isinstance(end, Solved) and not check_plan(parse_plan(plan_to_dict(ws, end.plan, end.stats)))
            dt = time.perf_counter() - t0
            solved += ok
            times.append(dt)
            if out:
                out.write(json.dumps({"scene": scene, "seed": seed, "objects": n, "solved": ok,
                                      "strategy": end.stats.strategy, "seconds": round(dt, 3),
                                      "plan_length": end.stats.plan_length, "reason": end.stats.reason}) + "\n")
                out.flush()
        rate = solved / args.seeds
        worst_rate = min(worst_rate, rate)
        print(f"{scene}: {n} objects, solved {solved}/{args.seeds} ({100 * rate:.1f}%), "
              f"median {statistics.median(times):.2f} s, worst {max(times):.2f} s", flush=True)
    return 0 if worst_rate >= 0.98 else 1


if __name__ == "__main__":
    sys.exit(main())
