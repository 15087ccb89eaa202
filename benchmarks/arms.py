"""Bring-your-own-arm check: build each scene, solve random problems, and re-check every plan with check_plan.

For each scene: the build (or cache load) and its grasp counts, then `--problems` random problems of
`--objects` objects (seeds 0..problems-1, as `slrs plan SCENE --seed N --objects K` draws them), each solved
by `--algorithm` within `--budget` seconds, and every plan written as a plan file and replayed by
check_plan. Prints one JSON line per problem on stderr and a JSON summary.

    python benchmarks/arms.py [--scenes scenes/kinova_gen3_robotiq.toml scenes/franka_fr3.toml] [--problems 20]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from slrs.model.plan_format import parse_plan  # noqa: E402
from slrs.rearrange.events import Solved  # noqa: E402
from slrs.rearrange.plan_file import plan_to_dict  # noqa: E402
from slrs.rearrange.problem import random_problem  # noqa: E402
from slrs.rearrange.registry import ALGORITHMS, needs_spite  # noqa: E402
from slrs.rearrange.solver import Solver  # noqa: E402
from slrs.validity.plan_check import check_plan  # noqa: E402
from slrs.workspace import load_workspace  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", nargs="+", default=[str(ROOT / "scenes" / f"{name}.toml")
                                                    for name in ("kinova_gen3_robotiq", "franka_fr3")])
    ap.add_argument("--problems", type=int, default=20)
    ap.add_argument("--objects", type=int, default=3)
    ap.add_argument("--algorithm", default="slrs", choices=ALGORITHMS)
    ap.add_argument("--budget", type=float, default=30.0)
    args = ap.parse_args()
    out = {}
    for scene in args.scenes:
        t0 = time.perf_counter()
        ws = load_workspace(scene)
        s = ws.summary()
        spite = None
        if needs_spite(args.algorithm, "random"):
            from slrs.spite.labels import Spite

            spite = Spite.build(ws)
        rec = {"build": {k: s[k] for k in ("nodes", "edges", "grasps", "placements", "placements_grasped",
                                           "build_s", "load_s", "cached", "srdf_pairs_in_contact")},
               "spite_s": round(time.perf_counter() - t0 - ws.load_s, 1), "problems": args.problems, "solved": 0,
               "check_plan_passed": 0, "solve_s": []}
        for seed in range(args.problems):
            problem = random_problem(ws, args.objects, seed)
            end = Solver(ws, problem, args.algorithm, args.budget, seed=seed, spite=spite).run()
            line = {"scene": ws.scene.name, "seed": seed, "solved": isinstance(end, Solved),
                    "s": round(end.stats.total_s, 2)}
            if isinstance(end, Solved):
                rec["solved"] += 1
                rec["solve_s"].append(round(end.stats.total_s, 2))
                problems = check_plan(parse_plan(plan_to_dict(ws, end.plan, end.stats)))
                line["check_plan"] = problems[:3]
                rec["check_plan_passed"] += int(not problems)
            print(json.dumps(line), file=sys.stderr, flush=True)
        out[ws.scene.name] = rec
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
