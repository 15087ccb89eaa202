"""Plans slrs reports are free in continuous time, by an independent replay (yourdfpy + fcl objects made in
tests/independent.py, none of slrs' checking): no contact deeper than 0.01 mm, on the default shelf (LRS and
sLRS), the mixed shelf (cylinders of two sizes and a box) and the shelf with static obstacles.

Lean on purpose (at most 14 plans, each segment sampled at 1/4 of the resolution plus a fine scan around its closest
approach); benchmarks/replay.py replays 500 plans at 1/16 of the resolution.
"""

from __future__ import annotations

import math

import pytest

from slrs.model.plan_format import parse_plan
from slrs.rearrange.events import Solved
from slrs.rearrange.plan_file import plan_to_dict
from slrs.rearrange.problem import random_problem
from slrs.rearrange.solver import Solver
from slrs.validity.plan_check import check_plan
from slrs.workspace import load_workspace
from tests.independent import PlanReplay

DEPTH = 1e-5  # m: the deepest contact allowed (0.01 mm)


def _replay(ws, problem, algorithm: str, seed: int, spite=None, must_solve: bool = True) -> bool:
    # A work bound, not seconds, so the outcome does not depend on the load (the runs here need 3 to 51).
    end = Solver(ws, problem, algorithm, math.inf, seed=seed, spite=spite, max_expansions=200, strategy="random").run()
    if not must_solve and not isinstance(end, Solved):
        return False
    assert isinstance(end, Solved), end
    data = plan_to_dict(ws, end.plan, end.stats)
    assert check_plan(parse_plan(data)) == []
    replay = PlanReplay(data, factor=4, scan=16)
    assert replay.run() <= DEPTH, (ws.scene.name, algorithm, seed, replay.deepest)
    return True


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12, 13, 14])
def test_default_shelf_plans_replay_free(ws, spite, seed) -> None:
    problem = random_problem(ws, 3, seed)
    _replay(ws, problem, "lrs", seed)
    _replay(ws, problem, "slrs", seed, spite)


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["shelf_mixed", "shelf_obstacle"])
def test_plans_with_boxes_and_static_obstacles_replay_free(scene) -> None:
    ws = load_workspace(scene)
    # The scene's objects, with their shapes (both scenes have a box, the crate), at random places; some
    # random problems with all of them have no plan (the search is exhausted), which is not what is tested.
    names = list(ws.scene.object_names)
    solved = [_replay(ws, random_problem(ws, len(names), seed, names=names), "lrs", seed, must_solve=False)
              for seed in (1, 2, 3)]
    assert sum(solved) >= 2, solved


def test_the_replays_own_forward_kinematics_match_yourdfpy(ws) -> None:
    """PlanReplay poses links by its own product of yourdfpy's parsed joints; it must be yourdfpy's answer."""
    import numpy as np

    from tests.independent import ReferenceArm

    arm = ReferenceArm(ws.robot.urdf_path, ws.scene.base_pose, list(ws.robot.joint_names))
    rng = np.random.default_rng(7)
    for q in rng.uniform(ws.robot.lower, ws.robot.upper, (20, ws.robot.dof)):
        arm.urdf.update_cfg(dict(zip(arm.joint_names, q)))
        mine = arm.link_poses(q)
        for link in ("upper_arm_link", "forearm_link", "wrist_3_link", "tool0"):
            assert np.allclose(mine[link], arm.urdf.get_transform(link), atol=1e-9), link
