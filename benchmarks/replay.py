"""Independent replay of many reported plans: is every plan free in continuous time?

Solves random problems (LRS and sLRS, several scenes and seeds) and replays each plan with
tests/independent.PlanReplay (yourdfpy + its own fcl objects, none of slrs' checking: every segment
sampled at resolution/16, plus a fine scan around each segment's closest approach), and with slrs'
own check_plan. Prints one JSON line per plan on stderr as it goes, and one JSON summary: plans, the
deepest contact found (m), how many plans exceed 0.01 mm, and check_plan's disagreements.

    python benchmarks/replay.py --plans 500 [--scenes shelf_3x6 shelf_mixed shelf_obstacle] [--factor 16]
    python benchmarks/replay.py --plans 20 --scenes shelf_3x6 --objects 9 --strategy staged
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from slrs.model.plan_format import parse_plan  # noqa: E402
from slrs.rearrange.events import Solved  # noqa: E402
from slrs.rearrange.plan_file import plan_to_dict  # noqa: E402
from slrs.rearrange.problem import random_problem  # noqa: E402
from slrs.rearrange.registry import ALGORITHMS, STRATEGIES, needs_spite  # noqa: E402
from slrs.rearrange.solver import Solver  # noqa: E402
from slrs.validity.plan_check import check_plan  # noqa: E402
from slrs.workspace import load_workspace  # noqa: E402
from tests.independent import PlanReplay  # noqa: E402

DEPTH = 1e-5  # m: 0.01 mm


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--plans", type=int, default=500)
    ap.add_argument("--scenes", nargs="+", default=["shelf_3x6", "shelf_mixed", "shelf_obstacle"])
    ap.add_argument("--algorithms", nargs="+", default=list(ALGORITHMS), choices=ALGORITHMS)
    ap.add_argument("--objects", type=int, default=3)
    ap.add_argument("--strategy", default="random", choices=STRATEGIES,
                    help="the solver's search strategy (buffers and staged also shorten validated plans)")
    ap.add_argument("--budget", type=float, default=30.0)
    ap.add_argument("--factor", type=int, default=16, help="samples per waypoint step (resolution / factor)")
    ap.add_argument("--scan", type=int, default=32, help="fine samples around each segment's closest approach")
    args = ap.parse_args()
    t0 = time.perf_counter()
    out = {"plans": 0, "unsolved": 0, "deepest_m": 0.0, "closest_m": float("inf"), "deeper_than_0.01mm": 0,
           "check_plan_rejects": 0, "factor": args.factor, "strategy": args.strategy, "objects": args.objects,
           "per_scene": {}}
    per = -(-args.plans // len(args.scenes))  # plans per scene
    for scene in args.scenes:
        ws = load_workspace(scene)
        sp = None
        if any(needs_spite(alg, args.strategy) for alg in args.algorithms):
            from slrs.spite.labels import Spite

            sp = Spite.build(ws)
        rec = {"plans": 0, "deepest_m": 0.0, "closest_m": float("inf")}
        names = list(ws.scene.object_names)[: args.objects] if len(ws.scene.object_names) >= args.objects else None
        seed = 0
        while rec["plans"] < per and out["plans"] < args.plans:
            seed += 1
            problem = random_problem(ws, args.objects, seed, names=names)
            for alg in args.algorithms:
                if rec["plans"] >= per:
                    break
                spite = sp if needs_spite(alg, args.strategy) else None
                end = Solver(ws, problem, alg, args.budget, seed=seed, spite=spite, strategy=args.strategy).run()
                if not isinstance(end, Solved):
                    out["unsolved"] += 1
                    continue
                data = plan_to_dict(ws, end.plan, end.stats)
                rejected = check_plan(parse_plan(data))
                replay = PlanReplay(data, factor=args.factor, scan=args.scan)
                deep = replay.run()
                rec["plans"] += 1
                out["plans"] += 1
                out["check_plan_rejects"] += int(bool(rejected))
                rec["deepest_m"] = max(rec["deepest_m"], deep)
                rec["closest_m"] = min(rec["closest_m"], replay.closest)
                out["deepest_m"] = max(out["deepest_m"], deep)
                out["closest_m"] = min(out["closest_m"], replay.closest)
                out["deeper_than_0.01mm"] += int(deep > DEPTH)
                print(json.dumps({"scene": scene, "seed": seed, "algorithm": alg, "deepest_m": deep,
                                  "closest_m": replay.closest, "where": replay.deepest[1],
                                  "check_plan": rejected[:1], "plans": out["plans"],
                                  "s": round(time.perf_counter() - t0, 1)}), file=sys.stderr, flush=True)
        out["per_scene"][scene] = rec
    out["seconds"] = round(time.perf_counter() - t0, 1)
    print(json.dumps(out))
    return 0 if out["deeper_than_0.01mm"] == 0 and out["check_plan_rejects"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
