"""slrs: semi-lazy rearrangement planning with SPITE dynamic roadmaps.

The names below are the library's API. A minimal run:

    ws = slrs.load_workspace("shelf_3x6")          # robot, collision checker, grasps, roadmap (cached)
    problem = slrs.random_problem(ws, 3, seed=0)
    solver = slrs.Solver(ws, problem, "slrs", spite=slrs.Spite.build(ws))
    result = solver.run()                          # slrs.Solved or slrs.Failed

`Solver.events()` yields the same search as typed events (`Expanded`, `ActionValidated`, ...).
Helpers that only a viewer needs (drawing, tree-status aliases) live in `slrs.drawing`.

Importing `slrs` loads no submodule: each name is imported on first use, so `slrs --help` does not
pay for numpy, fcl and trimesh. Type checkers read the imports under `TYPE_CHECKING` instead.
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from slrs.cli import main as cli_main
    from slrs.core.cache import CacheError
    from slrs.core.errors import SlrsError
    from slrs.core.extras import MissingExtraError, require
    from slrs.core.progress import ProgressFn, TqdmProgress, no_progress
    from slrs.core.version import VERSION as __version__
    from slrs.geometry.shapes import Placed, Shape, ShapeError
    from slrs.model.plan_format import PlanFile, PlanFileError, load_plan
    from slrs.model.robot import RobotError
    from slrs.model.scene import Scene, SceneSpec, bundled_scene_names, load_scene, scene_from_bytes, scene_to_toml
    from slrs.model.scene_spec import SceneError
    from slrs.rearrange.constraints import REACHABILITY_MODES
    from slrs.rearrange.events import (
        ActionFailed,
        ActionValidated,
        CandidatePlan,
        Event,
        Expanded,
        Failed,
        FailureKind,
        NodeStatus,
        Perturbation,
        PerturbationFailure,
        Plan,
        ReachabilityPruned,
        Solved,
        Stats,
        TreeNode,
        Weighted,
    )
    from slrs.rearrange.plan_file import plan_to_dict, save_plan
    from slrs.rearrange.problem import Problem, ProblemError, problem_from_names, problem_from_scene, random_problem
    from slrs.rearrange.registry import (
        ALGORITHMS,
        STRATEGIES,
        Algorithm,
        AlgorithmInfo,
        Strategy,
        StrategyInfo,
        needs_spite,
        resolve_strategy,
        strategy_help,
    )
    from slrs.rearrange.solver import Solver
    from slrs.rearrange.timing import arm_limits, timed_trajectory
    from slrs.rearrange.weighting import transfer_estimate
    from slrs.roadmap.graph import RoadmapError
    from slrs.spite.labels import INVALID, UNKNOWN, VALID, Spite, SpiteError
    from slrs.validity.plan_check import check_plan
    from slrs.workspace import Workspace, load_workspace

# Where each public name lives (the same imports as above; tests/lib/test_api.py checks that they agree).
# "name:attribute" when the public name differs from the module's.
_EXPORTS: dict[str, tuple[str, ...]] = {
    # errors
    "slrs.core.errors": ("SlrsError",),
    "slrs.core.extras": ("MissingExtraError", "require"),
    "slrs.core.cache": ("CacheError",),
    "slrs.model.robot": ("RobotError",),
    "slrs.model.scene_spec": ("SceneError",),
    "slrs.roadmap.graph": ("RoadmapError",),
    # progress
    "slrs.core.progress": ("ProgressFn", "TqdmProgress", "no_progress"),
    "slrs.core.version": ("__version__:VERSION",),
    # scenes and the shapes in them
    "slrs.geometry.shapes": ("Placed", "Shape", "ShapeError"),
    "slrs.model.scene": ("Scene", "SceneSpec", "bundled_scene_names", "load_scene", "scene_from_bytes",
                         "scene_to_toml"),
    # the workspace: robot, collision checker, grasps and roadmap of a scene
    "slrs.workspace": ("Workspace", "load_workspace"),
    # SPITE and the transfer paths sLRS weighs with it
    "slrs.spite.labels": ("INVALID", "UNKNOWN", "VALID", "Spite", "SpiteError"),
    "slrs.rearrange.weighting": ("transfer_estimate",),
    # problems, the solver and its events
    "slrs.rearrange.problem": ("Problem", "ProblemError", "problem_from_names", "problem_from_scene",
                               "random_problem"),
    "slrs.rearrange.constraints": ("REACHABILITY_MODES",),
    "slrs.rearrange.solver": ("Solver",),
    "slrs.rearrange.events": ("ActionFailed", "ActionValidated", "CandidatePlan", "Event", "Expanded", "Failed",
                              "FailureKind", "NodeStatus", "Perturbation", "PerturbationFailure", "Plan",
                              "ReachabilityPruned", "Solved", "Stats", "TreeNode", "Weighted"),
    # the algorithms and strategies, each described once (what the CLI, benchmarks and workbench list)
    "slrs.rearrange.registry": ("ALGORITHMS", "STRATEGIES", "Algorithm", "AlgorithmInfo", "Strategy", "StrategyInfo",
                                "needs_spite", "resolve_strategy", "strategy_help"),
    # plan files and their check
    "slrs.model.plan_format": ("PlanFile", "PlanFileError", "load_plan"),
    "slrs.rearrange.plan_file": ("plan_to_dict", "save_plan"),
    # trajectories timed within the arm's limits
    "slrs.rearrange.timing": ("arm_limits", "timed_trajectory"),
    "slrs.validity.plan_check": ("check_plan",),
    # the `slrs` command
    "slrs.cli": ("cli_main:main",),
}

__all__ = [
    "__version__",
    "ALGORITHMS",
    "INVALID",
    "REACHABILITY_MODES",
    "STRATEGIES",
    "UNKNOWN",
    "VALID",
    "ActionFailed",
    "ActionValidated",
    "Algorithm",
    "AlgorithmInfo",
    "CacheError",
    "CandidatePlan",
    "Event",
    "Expanded",
    "Failed",
    "FailureKind",
    "MissingExtraError",
    "NodeStatus",
    "Perturbation",
    "PerturbationFailure",
    "Placed",
    "Plan",
    "PlanFile",
    "PlanFileError",
    "Problem",
    "ProblemError",
    "ProgressFn",
    "ReachabilityPruned",
    "RoadmapError",
    "RobotError",
    "Scene",
    "SceneError",
    "SceneSpec",
    "Shape",
    "ShapeError",
    "SlrsError",
    "Solved",
    "Solver",
    "Spite",
    "SpiteError",
    "Stats",
    "Strategy",
    "StrategyInfo",
    "TqdmProgress",
    "TreeNode",
    "Weighted",
    "Workspace",
    "arm_limits",
    "bundled_scene_names",
    "check_plan",
    "cli_main",
    "load_plan",
    "load_scene",
    "load_workspace",
    "needs_spite",
    "no_progress",
    "plan_to_dict",
    "problem_from_names",
    "problem_from_scene",
    "random_problem",
    "require",
    "resolve_strategy",
    "save_plan",
    "scene_from_bytes",
    "scene_to_toml",
    "strategy_help",
    "timed_trajectory",
    "transfer_estimate",
]

_WHERE = {name.partition(":")[0]: (module, name.partition(":")[2] or name)
          for module, names in _EXPORTS.items() for name in names}


def __getattr__(name: str) -> Any:
    """Import a public name's module on first use and keep the name, so later look-ups skip this."""
    if name in _WHERE:
        module, attr = _WHERE[name]
        value = getattr(import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'slrs' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
