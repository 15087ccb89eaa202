"""Self-contact in reported plans, with every link pair checked that no joint joins.

Solves random problems as `slrs plan SCENE --seed N --algorithm A` does (each scene's default objects) and
checks every motion of each plan in continuous time (slrs.validity.continuous, contact only) for contact
between every pair of robot bodies except those a URDF joint joins (parent and child link) and those on
one rigid frame (they never move against each other): more pairs than the planner checks, since it trusts
the SRDF's disabled pairs once the build has verified them on the roadmap. Prints one JSON line per plan
with contact on stderr, then a JSON summary per scene: problems, solved, plans with self-contact, and the
pairs found.

    python benchmarks/self_contact.py [--scenes shelf_3x6 shelf_mixed] [--problems 100] [--algorithm slrs]

The seeds are 1..problems-1 and 513 (the seed of a plan that folded the UR5's wrist into its forearm
while the SRDF's forearm-wrist pairs went unchecked).
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from slrs.model.robot import Robot  # noqa: E402
from slrs.rearrange.events import Solved  # noqa: E402
from slrs.rearrange.problem import random_problem  # noqa: E402
from slrs.rearrange.registry import ALGORITHMS, needs_spite  # noqa: E402
from slrs.rearrange.solver import Solver  # noqa: E402
from slrs.validity.continuous import MotionChecker  # noqa: E402
from slrs.workspace import Workspace, load_workspace  # noqa: E402


def all_pairs(robot: Robot) -> np.ndarray:
    """Body pairs (K, 2) not joined by a URDF joint and not on one rigid frame."""
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(robot.urdf_path), build_scene_graph=False, load_meshes=False,
                              load_collision_meshes=False, build_collision_scene_graph=False)
    joined = {frozenset((j.parent, j.child)) for j in urdf.robot.joints}
    b = robot.bodies
    return np.array([(i, k) for i in range(len(b)) for k in range(i + 1, len(b))
                     if frozenset((b[i].link, b[k].link)) not in joined and b[i].frame != b[k].frame],
                    dtype=int).reshape(-1, 2)


def self_contact(ws: Workspace, plan_motions: list[np.ndarray], pairs: np.ndarray) -> list[tuple[str, str]]:
    """The body pairs (link names) in contact anywhere along the plan's motions (the empty arm; contact only)."""
    view = copy.copy(ws.checker)
    view.self_pairs = pairs
    mc = MotionChecker(view, 0.0, (), ws.scene.planner.resolution)
    bad = [P for P in plan_motions if not mc.path_free(P, None, None, check_self=True, check_static=False)]
    found = []
    for i, k in pairs.tolist():
        view.self_pairs = np.array([[i, k]])
        if any(not mc.path_free(P, None, None, check_self=True, check_static=False) for P in bad):
            found.append((ws.checker.body_names[i], ws.checker.body_names[k]))
    return found


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", nargs="+", default=["shelf_3x6", "shelf_mixed"])
    ap.add_argument("--problems", type=int, default=100)
    ap.add_argument("--algorithm", default="slrs", choices=ALGORITHMS)
    ap.add_argument("--budget", type=float, default=60.0, help="time budget per problem (s), as slrs plan's")
    args = ap.parse_args()
    seeds = list(range(1, args.problems)) + [513]
    summary = {}
    for scene in args.scenes:
        t0 = time.perf_counter()
        ws = load_workspace(scene)
        spite = None
        if needs_spite(args.algorithm, "random"):
            from slrs.spite.labels import Spite

            spite = Spite.build(ws)
        pairs = all_pairs(ws.robot)
        n = len(ws.scene.object_names) or 3
        rec = {"problems": len(seeds), "solved": 0, "plans_with_self_contact": 0, "pairs_found": {},
               "pairs_checked": len(pairs), "planner_checks": len(ws.checker.self_pairs),
               "srdf_pairs_in_contact": ws.summary()["srdf_pairs_in_contact"]}
        for seed in seeds:
            problem = random_problem(ws, n, seed)
            end = Solver(ws, problem, args.algorithm, args.budget, seed=seed, spite=spite).run()
            if not isinstance(end, Solved):
                continue
            rec["solved"] += 1
            motions = [np.asarray(m.path, dtype=float) for a in end.plan.actions for m in a.motions]
            found = self_contact(ws, motions, pairs)
            if found:
                rec["plans_with_self_contact"] += 1
                for a, b in found:
                    rec["pairs_found"][f"{a}/{b}"] = rec["pairs_found"].get(f"{a}/{b}", 0) + 1
                print(json.dumps({"scene": scene, "seed": seed, "pairs": found}), file=sys.stderr, flush=True)
        rec["seconds"] = round(time.perf_counter() - t0, 1)
        summary[scene] = rec
    print(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
